"""The thesis planner against the thesis's own Fortran.

Data: tests/data/oracle_thesis_task.json, copied from the oracle's DIAG.TXT / summary.txt (source named there).
"""

import json
from pathlib import Path

import numpy as np
import pytest

from trajopt.core.result import ConstraintSet
from trajopt.core.robots import irb6
from trajopt.core.tasks import thesis_task
from trajopt.core.validation import Tolerances, validate
from trajopt.planner import PlannerOptions, plan_ap, step1_shape_constraints

# What the planner promises: torques within its step-6 convergence tolerance (ERROR = 0.05, section 4.2.2).
# The table checks every method at the common 1 % (trajopt.core.validation.LIMIT_TOLERANCE).
PLANNER_PROMISE = Tolerances(torque_ratio=1.05)

ORACLE = json.loads((Path(__file__).parent / "data" / "oracle_thesis_task.json").read_text())["cases"]
REQUIRED_REL = 0.01  # the "within 1%" for motion and via times
# The oracle runs in REAL*4 (about 1e-7 relative); its segment model agrees with this float64 port to:
MODEL_ANGLE_ABS_RAD = 1e-5
MODEL_SPEED_ABS_RAD_S = 5e-5
MODEL_TIME_ABS_S = 2e-5
MODEL_BOUND_REL = 1e-3
DURATION_REL_REAL4 = 1e-5
STEP1_ABS = 2e-6  # DELTA, EW, DLL (printed with 7-8 digits)
STEP1_AL_ABS_DEG = 1e-3
CASES = [("main_A", "listing", "MOVEA"), ("main_B", "listing", "MOVEL"),
         ("eqfix_A", "text", "MOVEA"), ("eqfix_B", "text", "MOVEL")]
TABLE_4_2_S = {"A": 1.71, "B": 1.60}  # the thesis's printed times (2 digits); the oracle's are the reference


@pytest.fixture(scope="module")
def robot():
    return irb6()


@pytest.fixture(scope="module")
def plans(robot):
    return {key: plan_ap(robot, thesis_task(cmd), PlannerOptions(variant=v)) for key, v, cmd in CASES}


@pytest.mark.parametrize("key,variant,cmd", CASES)
def test_motion_time_iterations_limiting_joints(plans, key, variant, cmd):
    o, res = ORACLE[key], plans[key]
    d = res.diagnostics
    assert res.duration_s == pytest.approx(o["ttotal_s"], rel=REQUIRED_REL)
    assert res.duration_s == pytest.approx(o["ttotal_s"], rel=DURATION_REL_REAL4)
    assert np.allclose(d.via_times_s, o["btime_s"], rtol=REQUIRED_REL)
    assert d.limiting_joints == o["lent"]
    assert d.iterations_phase1 == o["iterations"][0]
    phase2 = o["iterations"][1] if len(o["iterations"]) > 1 else 0
    assert d.iterations_phase2 == phase2
    assert d.rectified_segments == [j + 1 for j, f in enumerate(o["lpoint"]) if f]
    if variant == "listing":  # Table 4.2 prints two digits (1.71 s, 1.60 s); the listing is within 2% of it
        assert res.duration_s == pytest.approx(TABLE_4_2_S[key[-1]], rel=0.02)


@pytest.mark.parametrize("key,variant,cmd", CASES)
def test_segment_model_matches_diag(plans, key, variant, cmd):
    m = plans[key].diagnostics.segment_model
    seg = np.array(ORACLE[key]["seg"])
    J, Ij, K = (seg[:, :3].astype(int) - 1).T
    dA = (seg[:, 3] - m.A[Ij, J, K] + np.pi) % (2 * np.pi) - np.pi  # theta5 is 270 deg there, -90 deg here
    assert np.max(np.abs(dA)) < MODEL_ANGLE_ABS_RAD
    assert np.max(np.abs(seg[:, 4] - m.C[Ij, J, K])) < MODEL_SPEED_ABS_RAD_S
    assert np.max(np.abs(seg[:, 5] - m.T[Ij, J, K])) < MODEL_TIME_ABS_S
    assert np.max(np.abs(seg[:, 6] / m.vmax[Ij, J, K] - 1)) < MODEL_BOUND_REL
    assert np.max(np.abs(seg[:, 7] / m.amax[Ij, J, K] - 1)) < MODEL_BOUND_REL


@pytest.mark.parametrize("key,variant", [("main_B", "listing"), ("eqfix_B", "text")])
def test_step1_matches_diag(robot, key, variant):
    o = ORACLE[key]
    sc = step1_shape_constraints(robot, thesis_task("MOVEL"), epsilon=0.10, variant=variant)
    assert np.allclose(sc.delta, o["delta"], atol=STEP1_ABS)
    assert np.allclose(sc.joint_unit_velocity, o["ew"], atol=STEP1_ABS)
    assert np.allclose(sc.rectification_distance_m, o["dll"], atol=STEP1_ABS)
    al = np.degrees(sc.rectification_q)
    d = (al - np.array(o["al_deg"]) + 180.0) % 360.0 - 180.0
    assert np.max(np.abs(d)) < STEP1_AL_ABS_DEG


@pytest.mark.parametrize("key,variant,cmd", CASES)
def test_validator_and_torques(robot, plans, key, variant, cmd):
    res = plans[key]
    rep = validate(res.trajectory, robot, thesis_task(cmd).joint_points(robot), constraint_set=res.constraint_set,
                   tolerances=PLANNER_PROMISE)
    assert res.constraint_set is ConstraintSet.TORQUE
    if key == "eqfix_A":
        # the oracle's eqfix case A takes theta3 to 297.55 deg (limit 295): the planner keeps no position limits
        assert rep.failures and all("position limits" in f for f in rep.failures)
        reach_deg = np.degrees(robot.limits.q_upper_rad[2] + rep.position_violation_rad[2])
        assert reach_deg == pytest.approx(297.55, abs=0.02)
    else:
        assert rep.passed, rep.failures
    oracle_ratio = np.array(ORACLE[key]["peak_torque_percent"]) / 100
    # the oracle samples 200 points, the validator every ms: the peaks agree to within the sampling's 1%
    assert np.allclose(rep.peak_torque_ratio, oracle_ratio, atol=0.012)
    assert rep.via_joint_error_rad.max() < 1e-9
    assert res.diagnostics.peak_speed_ratio_model == pytest.approx(rep.peak_speed_ratio.tolist(), abs=1e-6)


def test_keep_position_limits_fixes_text_case_a(robot):
    task = thesis_task("MOVEA")
    res = plan_ap(robot, task, PlannerOptions(variant="text", keep_position_limits=True))
    rep = validate(res.trajectory, robot, task.joint_points(robot))
    assert rep.passed, rep.failures
    assert res.diagnostics.forced_stops
    assert res.duration_s > ORACLE["eqfix_A"]["ttotal_s"]  # stopping at a via point costs time


@pytest.mark.parametrize("variant", ["listing", "text"])
@pytest.mark.parametrize("cmd", ["MOVEA", "MOVEL"])
def test_keep_speed_limits(robot, variant, cmd):
    task = thesis_task(cmd)
    res = plan_ap(robot, task, PlannerOptions(variant=variant, constraint_set="torque+speed"))
    rep = validate(res.trajectory, robot, task.joint_points(robot), constraint_set=res.constraint_set,
                   tolerances=PLANNER_PROMISE)
    assert res.constraint_set is ConstraintSet.TORQUE_SPEED
    if (variant, cmd) == ("listing", "MOVEL"):
        # the listing's rectification test rectifies segment 2 too (FORKIN's pitch against the task's 135 deg);
        # with the speeds capped, step 6's per-motor scaling then leaves motor 3 at 1.090 x its limit, and the
        # diagnostics say so
        assert res.diagnostics.rectified_segments == [1, 2, 3]
        assert rep.failures and all("torque" in f for f in rep.failures), rep.failures
        assert rep.peak_torque_ratio[2] == pytest.approx(1.090, abs=1e-3)
        assert any(n.startswith("motor 3 reaches 1.090") for n in res.diagnostics.notes)
    else:
        assert rep.passed, rep.failures
    assert rep.peak_speed_ratio.max() <= 1.0 + 1e-9
    key = ("main_" if variant == "listing" else "eqfix_") + ("A" if cmd == "MOVEA" else "B")
    assert res.duration_s > ORACLE[key]["ttotal_s"]  # the speed limits cost time
