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
# the default planner lets the bounds only fall after 50 passes; on the two sample tasks where the program settles
# after a limit cycle of some 800 passes, that ends at 1.7871 / 1.9579 s against the program's 1.7827 / 1.9547 s
MONOTONE_TIME_REL = 5e-3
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
    # the listing's loop as the program runs it (no monotone passes): the referee's own behaviour
    res = solve("ap", robot, project_task(t), PlannerOptions(variant=variant, monotone_after_passes=None))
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
    assert res.planned, res.message  # ok, or validation_failed where the listing's plan leaves a position limit
    d = res.diagnostics
    assert res.duration_s == pytest.approx(o["ttotal_s"], rel=TIME_REL)
    assert d.limiting_joints == o["lent"]
    assert d.segment_durations_s == pytest.approx(o["tlent_s"], abs=SEGMENT_ABS_S)
    if abs(res.duration_s / o["ttotal_s"] - 1.0) < 1e-5:  # the same pass count unless the stopping rule flipped
        assert d.iterations_phase1 + d.iterations_phase2 == o["iterations"]
    assert [j + 1 in d.rectified_segments for j in range(len(o["lpoint"]))] == o["lpoint"]


def test_monotone_passes_end_the_program_s_limit_cycles_near_where_it_settles(robot):
    """Where the program needs some 800 passes (a limit cycle it leaves by chance), the default planner, whose
    bounds may only fall after 50 passes, plans the same task within 0.5 % of the program's motion time."""
    long = [t for t in DATA["tasks"] if t["oracle"]["listing"]["outcome"] == "planned"
            and t["oracle"]["listing"]["iterations"] > PHASE1_CAP]
    assert len(long) >= 2
    for t in long:
        res = solve("ap", robot, project_task(t), PlannerOptions(variant="listing"))
        assert res.planned, res.message
        assert res.diagnostics.iterations_phase1 > 50
        assert res.duration_s == pytest.approx(t["oracle"]["listing"]["ttotal_s"], rel=MONOTONE_TIME_REL)
