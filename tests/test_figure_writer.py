"""Reproduce's background figure writer (the figures of a row are drawn while the next rows are computed)."""

from types import SimpleNamespace

import pytest

from trajopt.bench.reproduce import Context, _FigureWriter
from trajopt.core.tasks import thesis_task


def test_figure_writer_draws_in_the_background_and_raises_its_errors(robot, tmp_path):
    from trajopt.bench.registry import solve

    ctx = Context(robot, thesis_task())
    res = solve("ila", robot, thesis_task())
    entry = {"row": "ila_a", "method": "ila", "case": "A", "constraint_set": "torque", "duration_s": res.duration_s,
             "_result": res}
    writer = _FigureWriter(ctx, tmp_path)
    writer.submit(entry)
    writer.close()
    assert (tmp_path / "path_ila_a.png").stat().st_size > 0 and (tmp_path / "torques_ila_a.png").stat().st_size > 0
    broken = dict(entry, row="broken", _result=SimpleNamespace(planned=True, trajectory=None, via_points_q=None))
    writer = _FigureWriter(ctx, tmp_path)
    writer.submit(broken)
    with pytest.raises(AttributeError):  # the drawing error reaches the caller of close()
        writer.close()
    assert not list(tmp_path.glob(".*.tmp*"))
