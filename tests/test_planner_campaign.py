"""The planner against the thesis's own program on a seeded sample of the differential campaign (no gfortran).

Data: tests/data/oracle_campaign/campaign_sample.json, written by ``experiments/oracle_campaign/run.py
--fixtures`` (the thesis's program, repaired, builds ``main`` and ``eqfix``, run by the oracle's ``oracle.py``).
"""

import json
from pathlib import Path

import pytest

from trajopt.bench.registry import solve
from trajopt.core.robots import irb6
from trajopt.core.tasks import Task, ViaPoint
from trajopt.planner import PlannerOptions

DATA = json.loads((Path(__file__).parent / "data" / "oracle_campaign" / "campaign_sample.json").read_text())
# The program runs in REAL*4: over the 2000-task campaign the motion times agree to 2.2e-7 (median), 1.0e-3
# (worst, a task whose 5% stopping rule flips after a different pass count, 66 vs 48 passes).
TIME_REL = 2e-3
SEGMENT_ABS_S = 5e-3  # [s] segment durations, same cause
PHASE1_CAP = 100  # PlannerOptions.max_iterations_phase1: the program has no cap
CASES = [(t["id"], v) for t in DATA["tasks"] for v in ("listing", "text")]


@pytest.fixture(scope="module")
def robot():
    return irb6()


def project_task(t: dict) -> Task:
    """The campaign's task: the program's VAL entry J makes segment J linear; point J + 1 carries it here."""
    return Task(tuple(ViaPoint(position_m=tuple(p[:3]), rpy_deg=tuple(p[3:]),
                               command=t["commands"][k - 1] if k else "MOVEA", name=f"P{k + 1}")
                      for k, p in enumerate(t["points"])))


def test_sample_covers_both_outcomes():
    outcomes = [t["oracle"][v]["outcome"] for t in DATA["tasks"] for v in ("listing", "text")]
    assert len(DATA["tasks"]) >= 60
    assert outcomes.count("planned") >= 40 and "refused" in outcomes and "loops" in outcomes


@pytest.mark.parametrize("task_id,variant", CASES)
def test_planner_matches_program(robot, task_id, variant):
    t = next(t for t in DATA["tasks"] if t["id"] == task_id)
    o = t["oracle"][variant]
    res = solve("ap", robot, project_task(t), PlannerOptions(variant=variant))
    if o["outcome"] == "planned" and o["iterations"] > PHASE1_CAP:
        # the program settles after a limit cycle of some 800 passes; the planner stops at its cap and says so
        assert not res.ok and "did not converge in 100 passes" in res.message
        return
    if o["outcome"] != "planned":
        assert not res.ok
        assert res.message and "Traceback" not in res.message
        if o["outcome"] == "refused":  # the program's INVKIN stops at a via or rectification point
            assert "inverse kinematics" in res.message
        else:  # the program loops: the planner stops at its iteration cap or at the loop, naming it
            assert "phase 1" in res.message or "pass" in res.message
        return
    assert res.ok, res.message
    d = res.diagnostics
    assert res.duration_s == pytest.approx(o["ttotal_s"], rel=TIME_REL)
    assert d.limiting_joints == o["lent"]
    assert d.segment_durations_s == pytest.approx(o["tlent_s"], abs=SEGMENT_ABS_S)
    if abs(res.duration_s / o["ttotal_s"] - 1.0) < 1e-5:  # the same pass count unless the stopping rule flipped
        assert d.iterations_phase1 + d.iterations_phase2 == o["iterations"]
    assert [j + 1 in d.rectified_segments for j in range(len(o["lpoint"]))] == o["lpoint"]
