"""ap_plus: feasibility without scaling, the deviation bound, the exact timing, and each improvement's switch."""

from pathlib import Path

import numpy as np
import pytest

from trajopt.bench.registry import solve
from trajopt.core.errors import InvalidInputError, TrajoptError
from trajopt.core.result import ConstraintSet
from trajopt.core.robots import irb6, make_robot
from trajopt.core.tasks import Task, ViaPoint, thesis_task
from trajopt.core.validation import validate
from trajopt.planner import PlannerOptions, plan_ap, step1_shape_constraints
from trajopt.planner.plus import ApPlusOptions, plan_ap_plus
from trajopt.planner.plus.driver import MIN_SHAPE_BOUND_M
from trajopt.planner.plus.knot_states import KnotStateProgramme
from trajopt.planner.plus.path import cubic_end_accelerations
from trajopt.planner.plus.timing import profile_duration_s, reconstruct, time_grid, topp_profile

BOUND_M = 0.03
THREE_CM_TARGET_S = 1.228  # [s] issue 15: the 3 cm row at most 1.10 x the 3 cm optimum the issue names (1.116 s)
QUICK = dict(max_evaluations=20)  # a short speed search for the random tasks
UNCAPPED_PROGRAMME_S = 3600.0  # [s] a wall-time cap no programme here reaches (their iteration caps stop them)
ACTIVE_RATIO = 0.99  # a time-optimal timing saturates some limit: its peak ratio is at least this
COMPOSITION_TOL_RAD = 1e-10  # q(s(t)) against the path at the grid points
PARALLEL_TOL = 1e-9  # |v - (v . e) e| at the via points
MIDPOINT_ROW_TOL = 1e-7  # relative: a torque at a midpoint row over its limit (toppra's LPs; measured 4.4e-8)
AP_ROBUST = dict(keep_position_limits=True, rescale_torque_ratio=1.0, phase2_time_convergence=True)


@pytest.fixture(scope="module")
def robot():
    return irb6()


@pytest.fixture(scope="module")
def planned(robot):
    task = thesis_task()
    return {"task": task, "default": plan_ap_plus(robot, task),
            "3cm": plan_ap_plus(robot, task, ApPlusOptions(max_deviation_m=BOUND_M)),
            # step 6's programme with step 1's directions kept; and without step 6 (the search's path)
            "3cm_kept": plan_ap_plus(robot, task, ApPlusOptions(max_deviation_m=BOUND_M, free_directions=False)),
            "3cm_search": plan_ap_plus(robot, task, ApPlusOptions(max_deviation_m=BOUND_M, knot_programme=False)),
            "search": plan_ap_plus(robot, task, ApPlusOptions(knot_programme=False)),
            "ap": plan_ap(robot, task, PlannerOptions())}


@pytest.mark.parametrize("key", ["default", "3cm"])
def test_thesis_task_passes_the_validator_without_scaling(robot, planned, key):
    res = planned[key]
    rep = validate(res.trajectory, robot, planned["task"].joint_points(robot), constraint_set=res.constraint_set)
    assert rep.passed, rep.failures
    # exact timing: some motor is at its limit (the timing is not slack) and none over it on dense samples
    assert ACTIVE_RATIO <= rep.peak_torque_ratio.max() <= 1.0 + 1e-9
    # faster than the thesis planner on the same task
    assert res.duration_s < planned["ap"].duration_s


def test_deviation_bound_holds_on_the_trajectory(robot, planned):
    res = planned["3cm"]
    # issue 15's target: at most 1.10 x the optimum bounded at 3 cm (casadi_dev3cm: 1.1125 s in trajopt reproduce)
    assert res.duration_s <= THREE_CM_TARGET_S
    rep = validate(res.trajectory, robot, planned["task"].joint_points(robot), step_s=2e-4)
    assert rep.max_deviation_cm <= 100 * BOUND_M
    assert max(res.diagnostics.deviation_m) <= BOUND_M
    assert np.allclose(res.diagnostics.deviation_m, rep.deviation_cm / 100, atol=1e-3)
    # the unbounded plan (the thesis's step 5) deviates more than the bound on this task
    assert planned["default"].diagnostics.max_deviation_m > BOUND_M


def test_step6_moving_stage_never_widens_the_shape(planned):
    """Without a bound, step 6's moving stage keeps every MOVEL segment within step 5's own deviation (case B: its
    result is kept from both of its starts, and the faster fixed stage's is the answer)."""
    d = planned["default"].diagnostics
    fixed, *moving = d.programme["stages"]
    assert [m["start"] for m in moving] == ["timed", "path"] and fixed["start"] == "timed"
    assert not fixed["moves_knots"]
    step5 = planned["search"].diagnostics.deviation_m
    for m in moving:
        assert m["moves_knots"] and m["kept"]
        np.testing.assert_allclose(m["bound_m"], np.maximum(step5, MIN_SHAPE_BOUND_M), rtol=0, atol=0)
        assert all(dev <= b for dev, b in zip(m["deviation_m"], m["bound_m"], strict=True))
    assert planned["default"].duration_s == min(s["duration_s"] for s in d.programme["stages"]) == fixed["duration_s"]


def test_step6_moves_a_knot_inside_every_movea_transition(robot, monkeypatch):
    """Case A (all MOVEA): the moving stage adds a free knot inside each of the 3 transitions and moves it; it is
    faster than the fixed stage (1.0379 s against 1.1749 s here) and its trajectory still visits the via points.
    Its two starts solve one programme (it depends on the stage, not on the start), built once."""
    task = thesis_task("MOVEA")
    solved_on = []
    solve_programme = KnotStateProgramme.solve

    def spy(self, *args, **kwargs):
        solved_on.append(self)
        return solve_programme(self, *args, **kwargs)

    monkeypatch.setattr(KnotStateProgramme, "solve", spy)
    res = plan_ap_plus(robot, task)
    d = res.diagnostics
    fixed, *moving = d.programme["stages"]
    assert [s.get("attempts") for s in (fixed, *moving)] == [1, 1, 1]  # no repair: one solve per start
    assert len(solved_on) == 3 and solved_on[1] is solved_on[2] is not solved_on[0]
    assert [m["start"] for m in moving] == ["timed", "path"]
    assert [m["moved_knots"] for m in moving] == [3, 3] and d.knot_kinds == ("via", "free") * 3 + ("via",)
    assert d.rectification_points == [0, 0, 0]  # a free knot is not a rectification point
    assert res.duration_s == min(m["duration_s"] for m in moving) < fixed["duration_s"]
    rep = validate(res.trajectory, robot, task.joint_points(robot), constraint_set=res.constraint_set)
    assert rep.passed, rep.failures
    # with both switches off, step 6 is its fixed stage alone (the ablation entry ap_plus_fixed_knots)
    off = plan_ap_plus(robot, task, ApPlusOptions(free_midpoints=False, free_rectification_points=False))
    assert off.diagnostics.knot_kinds == ("via",) * 4
    assert off.duration_s == pytest.approx(fixed["duration_s"], rel=1e-12)


def test_a_refinement_round_splits_every_transition_and_is_kept_only_when_faster(robot):
    """knot_refinements = 1 on case A: from the moving stage's path (3 free knots, 1.0379 s here) the round adds a
    free knot inside each of its 6 transitions, moves all 9 and is kept (1.0102 s here); the result still passes
    the validator and visits the via points. On case B the round is slower than the fixed stage's result it starts
    from, so that result stays the answer, to the bit."""
    task = thesis_task("MOVEA")
    # the programmes without their 30-s wall-time cap, so that the test does not depend on the machine's load: beside
    # another test file on a 2-core machine the round stopped at that cap after 81 iterations, which take about 4 s
    # idle, and was not kept (twenty-third session, in CI's command)
    base = plan_ap_plus(robot, task, ApPlusOptions(programme_max_time_s=UNCAPPED_PROGRAMME_S))
    res = plan_ap_plus(robot, task, ApPlusOptions(knot_refinements=1, programme_max_time_s=UNCAPPED_PROGRAMME_S))
    fixed, moving, moving_path, round_1 = res.diagnostics.programme["stages"]
    assert round_1["refinement"] and round_1["kept"] and round_1["moved_knots"] == 9
    assert res.diagnostics.knot_kinds == ("via", "free", "free", "free") * 3 + ("via",)
    assert round_1["duration_before_s"] == base.duration_s == min(moving["duration_s"], moving_path["duration_s"])
    assert res.duration_s == round_1["duration_s"] < base.duration_s
    rep = validate(res.trajectory, robot, task.joint_points(robot), constraint_set=res.constraint_set)
    assert rep.passed, rep.failures
    with pytest.raises(InvalidInputError, match="knot_refinements must be <= 4"):
        ApPlusOptions(knot_refinements=5)
    with pytest.raises(InvalidInputError, match="knot_refinements must be >= 0"):
        ApPlusOptions(knot_refinements=-1)


def test_a_refinement_round_that_is_not_faster_leaves_the_result(robot, planned):
    res = plan_ap_plus(robot, planned["task"], ApPlusOptions(knot_refinements=2))
    stages = res.diagnostics.programme["stages"]
    assert len(stages) == 4 and stages[3]["refinement"] and not stages[3]["kept"]  # the first round stops them
    assert stages[3]["reason"] == "not faster" and stages[3]["duration_s"] > planned["default"].duration_s
    assert res.duration_s == planned["default"].duration_s
    assert res.diagnostics.knot_kinds == planned["default"].diagnostics.knot_kinds


def test_movel_midpoints_split_every_movel_transition_within_step5s_shape(robot, planned):
    """movel_midpoints on case B (every segment MOVEL): the moving stage adds a free knot inside each transition
    between the default's knots, keeps every segment within step 5's deviation, and is faster than the default's
    fixed stage (1.1227 s from step 5's path, 1.1241 s from its timed states, against 1.1316 s here; which start
    wins follows the round-off: the timed one did, at 1.1224 s, before the programme's Hessian was assembled
    through the samples' states); the trajectory passes the validator."""
    res = plan_ap_plus(robot, planned["task"], ApPlusOptions(movel_midpoints=True))
    default = planned["default"]
    fixed, moving, moving_path = res.diagnostics.programme["stages"]
    kinds = res.diagnostics.knot_kinds
    assert kinds[::2] == default.diagnostics.knot_kinds and set(kinds[1::2]) == {"free"}
    assert fixed["duration_s"] == default.diagnostics.programme["stages"][0]["duration_s"]  # the same fixed stage
    assert moving_path["start"] == "path" and moving["start"] == "timed"
    assert moving["kept"] and moving_path["kept"]
    assert res.duration_s == min(moving["duration_s"], moving_path["duration_s"]) < default.duration_s
    step5 = planned["search"].diagnostics.deviation_m
    for stage in (moving, moving_path):
        np.testing.assert_allclose(stage["bound_m"], np.maximum(step5, MIN_SHAPE_BOUND_M), rtol=0, atol=0)
        assert all(dev <= b for dev, b in zip(stage["deviation_m"], stage["bound_m"], strict=True))
    rep = validate(res.trajectory, robot, planned["task"].joint_points(robot), constraint_set=res.constraint_set)
    assert rep.passed, rep.failures


# The joint points of the resolution suite's panda-cart-0004 (seed 82; experiments/suites/resolution.toml), whose IK
# put joint 5 of P2 on its upper limit (2.8973 rad)
PANDA_ON_A_LIMIT_RAD = [
    [-0.9015713327240888, -0.4972144236774814, 2.8260581684002264, -1.4274448276560223, 2.8475394144719113,
     0.8382358542308485, -1.0342634456685034],
    [2.287246140724115, 0.7744191581163781, 2.1474201847149113, -1.408539639833104, 2.8973, 0.37923143627418276,
     -0.12189227231952544],
    [0.7994546430152313, -1.0754947969142112, 0.3828261363235792, -2.201841637771871, -1.2936021171198933,
     1.1812498372652844, -1.7624615951074365],
    [1.5014267734294837, -1.1031903845269553, 0.01598772766212257, -0.8590742136891523, 0.03410745970197124,
     1.605605154776998, -0.8273253417531442],
    [-1.5567051279671953, -0.9902334970074992, -1.9203151308758826, -2.416385311274278, -2.5824711495839296,
     3.3771155642998876, -0.45507169727066704]]


def test_a_via_point_on_a_joint_limit_rests_that_joint_only():
    """A via point with a joint on its limit: every speed along step 1's direction crosses it, so step 5 comes to
    rest (3.40 s here; the knot-by-knot fallback's path, 3.50 s, is slower on this task), and step 6's programme
    holds that joint at rest there, its acceleration inside the limit, so its path keeps the limit and is kept
    (1.042 s from step 5's timed states, 1.036 s from its path). Before, every programme's path crossed the limit by
    0.005-0.06 deg and was refused, and the suite's panda-cart-0004 stayed at rest at every knot (3.134 s against an
    optimum of 0.83 s)."""
    panda = make_robot("panda")
    points = tuple(ViaPoint(q_rad=tuple(q), command="MOVEA" if k == 0 else "MOVEL")
                   for k, q in enumerate(PANDA_ON_A_LIMIT_RAD))
    task = Task(robot="panda", points=points)
    assert PANDA_ON_A_LIMIT_RAD[1][4] == panda.limits.q_upper_rad[4]
    res = plan_ap_plus(panda, task)
    d = res.diagnostics
    assert d.position_fallback == 0.0
    stages = d.programme["stages"]
    assert stages[0]["kept"] and any(s["kept"] for s in stages[1:])  # the fixed stage and a moving one
    assert res.duration_s < 0.5 * stages[0]["duration_before_s"]
    t_p2 = res.trajectory.via_times_s[1]
    assert res.trajectory.qd(np.array([t_p2]))[0, 4] == pytest.approx(0.0, abs=1e-9)
    assert res.trajectory.position_range()[1][4] <= panda.limits.q_upper_rad[4] + 1e-9
    rep = validate(res.trajectory, panda, task.joint_points(panda), constraint_set=res.constraint_set)
    assert rep.passed, rep.failures


# The joint points of the Panda suite's panda-joint-0001 (seed 82; experiments/suites/panda.toml): MOVEA, MOVEL, MOVEA,
# MOVEA
PANDA_START_PAST_A_LIMIT_RAD = [
    [1.8998667116273595, -1.290434094772787, 2.226638251663243, -2.692771586508775, 1.9382077868700383,
     1.0103250783056053, 1.1802123009385643],
    [-1.8007073681899852, 1.1935072787853445, -1.0106071490468975, -2.1138570872817786, -0.7975399366963596,
     3.272712496276223, -1.5450503671982434],
    [-1.755433449024526, -0.5393032823061775, -1.7477363157974812, -0.9414109076244705, 2.023465205094761,
     2.6704224452982643, 2.030837445376237],
    [-1.6601924534615333, -0.5952146141346755, -1.1452792904419515, -0.9351478957017121, -0.9503988342733665,
     0.7906357790058638, -2.229378322685411]]


def test_a_start_swinging_past_a_limit_leaves_step6_its_results():
    """panda-joint-0001: the quintics of step 5's timed states at the knots swing 52 deg past joint 4's limit in
    transition 2 (the path itself keeps it, 8-23 deg inside). The programme's position rows used to widen to such a
    start up to the limit itself, so both stages' converged paths touched the limit at their samples and crossed it
    between them (by 0.04 and 0.002 deg), and step 6 kept nothing (1.650 s, 2.1 x the suite's T*). Now the rows keep
    the band where the start is past the limit: the fixed stage is kept (0.922 s here); the moving stage from the
    timed states follows the round-off (with 1 MUMPS thread it stops at its iteration cap, its last iterate past the
    limit; with 2 it converged once), and the one from step 5's path is kept and faster (0.797 s here)."""
    panda = make_robot("panda")
    points = tuple(ViaPoint(q_rad=tuple(q), command=c)
                   for q, c in zip(PANDA_START_PAST_A_LIMIT_RAD, ("MOVEA", "MOVEL", "MOVEA", "MOVEA"), strict=True))
    task = Task(robot="panda", points=points)
    res = plan_ap_plus(panda, task)
    fixed, moving, moving_path = res.diagnostics.programme["stages"]
    step5 = fixed["duration_before_s"]
    assert fixed["kept"] and fixed["duration_s"] < 0.6 * step5
    assert moving["start"] == "timed"  # its outcome follows the round-off (see above): not asserted
    assert moving_path["start"] == "path" and moving_path["kept"]
    kept = [s["duration_s"] for s in (fixed, moving, moving_path) if s["kept"]]
    assert res.duration_s == min(kept) <= moving_path["duration_s"] < fixed["duration_s"]
    lo, hi = res.trajectory.position_range()
    assert np.all(lo >= np.asarray(panda.limits.q_lower_rad)) and np.all(hi <= np.asarray(panda.limits.q_upper_rad))
    rep = validate(res.trajectory, panda, task.joint_points(panda), constraint_set=res.constraint_set)
    assert rep.passed, rep.failures


# The joint points of the Panda suite's panda-joint-0012: MOVEA, MOVEL, MOVEL
PANDA_BULGE_RAD = [
    [0.9527377488858413, -0.3992112703878856, -0.24445211997249627, -1.5983993972777946, -0.7983898325949044,
     1.6956305532526261, 0.8352640061740422],
    [1.0160340747416976, 0.01418273212791532, -0.5901964441473055, -2.168591497947025, -2.050406663392234,
     1.4481624791616865, -2.0834265199025084],
    [1.5493936136394093, -0.9030776337760749, -2.2261372857768977, -2.172840042461582, 1.3424631455924083,
     3.169718212821365, -2.128893415901829]]


def test_a_path_past_a_limit_between_samples_is_repaired():
    """panda-joint-0012: both moving stages converge to paths that cross a joint limit between their samples (by 0.41
    and 0.23 deg); the rows of those transitions and joints move inside by twice the excess and the programme is solved
    again from its solution, once here, and its path keeps the limits (0.501 s here, against the fixed stage's 0.831
    s, which the plan was before: 2.1 x the suite's T*)."""
    panda = make_robot("panda")
    task = Task(robot="panda", points=tuple(ViaPoint(q_rad=tuple(q), command=c) for q, c in
                                            zip(PANDA_BULGE_RAD, ("MOVEA", "MOVEL", "MOVEL"), strict=True)))
    res = plan_ap_plus(panda, task)
    fixed, *moving = res.diagnostics.programme["stages"]
    assert fixed["attempts"] == 1 and fixed["kept"]
    assert all(m["kept"] and m["attempts"] == 2 for m in moving)
    assert res.duration_s == min(m["duration_s"] for m in moving) < 0.65 * fixed["duration_s"]
    lo, hi = res.trajectory.position_range()
    assert np.all(lo >= np.asarray(panda.limits.q_lower_rad)) and np.all(hi <= np.asarray(panda.limits.q_upper_rad))
    rep = validate(res.trajectory, panda, task.joint_points(panda), constraint_set=res.constraint_set)
    assert rep.passed, rep.failures


# The points of the Panda suite's panda-cart-0028 (seed 82; experiments/suites/panda.toml): position [m], roll-pitch-yaw
# [deg], command
PANDA_UNTIMED_LOCAL = [
    ((-0.17473631838098702, -0.41773878521325336, 0.3590951703137931),
     (133.56002718566248, -40.8514322777727, -68.69673403184717), "MOVEA"),
    ((0.511562142467328, 0.15785777761003097, 0.32959620717387006),
     (177.1726492034059, 23.32731779430935, -78.28710721901858), "MOVEA"),
    ((0.30207661438365746, -0.5604907151457701, 0.7049876512367597),
     (-92.65107686447433, 15.267375480300963, -146.70883314114167), "MOVEA"),
    ((0.8921297427927564, -0.15792749081327, 0.4857437920664097),
     (88.53946384951146, 55.718232874628846, 85.17367739153073), "MOVEL"),
    ((-0.7158716973112291, 0.6195478835191004, 0.35666558314332775),
     (108.87013771006175, -0.8946632326076449, -117.75471997203714), "MOVEA"),
    ((-0.7564028479972411, 0.24546319733311742, 0.4785600174871796),
     (128.77441589209886, -11.630792157202313, -142.440725419193), "MOVEL")]


def test_a_position_fallback_whose_path_cannot_be_timed_gives_way_to_the_other():
    """Without improvement 2 the speed search's path of panda-cart-0028 leaves a joint limit; the knot-by-knot
    fallback's path has no timing within the torque limits, so step 5 takes the global fallback's (every magnitude
    halved): the plan the suite had before the knot-by-knot fallback (1.4210 s), not an InfeasibleError."""
    panda = make_robot("panda")
    task = Task(robot="panda", points=tuple(ViaPoint(position_m=xyz, rpy_deg=rpy, command=c)
                                            for xyz, rpy, c in PANDA_UNTIMED_LOCAL))
    res = plan_ap_plus(panda, task, ApPlusOptions(boundary_accelerations=False))
    assert res.diagnostics.position_fallback == 0.5
    rep = validate(res.trajectory, panda, task.joint_points(panda), constraint_set=res.constraint_set)
    assert rep.passed, rep.failures


def test_step6_moving_stage_is_skipped_when_no_knot_can_move(robot):
    """Case A has no rectification point: without free_midpoints the moving stage has nothing to move, so it
    builds no programme (it would be the fixed stage's) and the fixed stage's result is the answer."""
    res = plan_ap_plus(robot, thesis_task("MOVEA"), ApPlusOptions(free_midpoints=False))
    fixed, moving = res.diagnostics.programme["stages"]  # no second start either
    assert moving["moves_knots"] and moving["moved_knots"] == 0 and "iterations" not in moving
    assert moving["reason"].startswith("no knot can move")
    assert fixed["kept"] and res.duration_s == fixed["duration_s"]


def test_fixed_stage_fallback_keeps_the_moving_stage_and_runs_the_fixed_one_only_without_it(robot, planned):
    """fixed_stage = "fallback": the moving stage first, the same programme as beside the fixed stage, so case B's
    result is the moving stage's of the default run to the bit (1.1506 s against the default's 1.1316 s here); where
    the moving stage has nothing to move, the fixed stage runs and its result is the answer."""
    task = planned["task"]
    res = plan_ap_plus(robot, task, ApPlusOptions(fixed_stage="fallback"))
    fixed, *moving = res.diagnostics.programme["stages"]
    assert fixed["reason"].startswith("not run") and "iterations" not in fixed and all(m["kept"] for m in moving)
    default_moving = planned["default"].diagnostics.programme["stages"][1:]
    assert [m["duration_s"] for m in moving] == [m["duration_s"] for m in default_moving]
    assert res.duration_s == min(m["duration_s"] for m in moving)
    assert res.duration_s >= planned["default"].duration_s
    rep = validate(res.trajectory, robot, task.joint_points(robot), constraint_set=res.constraint_set)
    assert rep.passed, rep.failures
    case_a = plan_ap_plus(robot, thesis_task("MOVEA"), ApPlusOptions(fixed_stage="fallback", free_midpoints=False))
    fixed, moving = case_a.diagnostics.programme["stages"]
    assert moving["reason"].startswith("no knot can move") and fixed["kept"]
    assert case_a.duration_s == fixed["duration_s"]
    with pytest.raises(InvalidInputError, match="fixed_stage must be one of always, fallback"):
        ApPlusOptions(fixed_stage="never")


def test_deviation_bound_it_cannot_meet_is_a_status_not_an_ok(robot):
    """With no rectification point allowed, segment 1 of case B keeps the hand 13 cm from its line after step 5
    (step 6 does not run on a result over the bound): the bound is a promise, so the result is not_converged naming
    the segment and the bound (it was an ok over the bound)."""
    res = solve("ap_plus", robot, thesis_task("MOVEL"), {"max_deviation_m": BOUND_M, "max_rectification_points": 0})
    assert res.status.value == "not_converged" and res.trajectory is None
    assert res.message.startswith("ap_plus: segment 1 (P1 -> P2) keeps the hand 12.9"), res.message
    assert "over the 3 cm bound" in res.message and "max_rectification_points" in res.message


@pytest.mark.parametrize("key", ["3cm_kept", "3cm_search"])
def test_via_speeds_keep_step_1_directions(planned, key):
    d = planned[key].diagnostics
    assert (d.programme is not None) == (key == "3cm_kept")
    if d.programme is not None:
        assert d.programme["kept"]
    path = d.path
    ew = d.shape.joint_unit_velocity
    v = path.qd(path.via_times_s)
    for p in range(1, len(v) - 1):
        assert np.linalg.norm(v[p] - (v[p] @ ew[p]) * ew[p]) < PARALLEL_TOL


def test_timing_composes_the_path_exactly(robot, planned):
    path = planned["3cm"].diagnostics.path
    grid = time_grid(path, 100)
    x = topp_profile(robot, path, grid, ConstraintSet.TORQUE, 0.0)
    traj = reconstruct(path, grid, x)
    assert np.abs(traj.q(traj.breakpoints_s) - path.q(grid)).max() < COMPOSITION_TOL_RAD
    sd = np.sqrt(x)
    assert np.abs(traj.qd(traj.breakpoints_s[1:-1]) - path.qd(grid[1:-1]) * sd[1:-1, None]).max() < 1e-9
    assert np.allclose(traj.q(traj.via_times_s), path.q(path.via_times_s), atol=COMPOSITION_TOL_RAD)


def _midpoint_torque_ratio(robot, path, grid, x) -> float:
    """Largest |motor torque| / limit at the grid intervals' midpoints of a profile (x linear in s per interval)."""
    h = np.diff(grid)
    s = grid[:-1] + 0.5 * h
    u = np.diff(x) / (2.0 * h)  # s_ddot, constant per interval
    xm = 0.5 * (x[:-1] + x[1:])
    q, dq, ddq = (path.evaluate(s, k) for k in range(3))
    tau = robot.inverse_dynamics_batch(q, dq * np.sqrt(xm)[:, None], ddq * xm[:, None] + dq * u[:, None])
    return float(np.max(np.abs(tau) / robot.limits.tau_max_nm))


def test_timing_midpoint_rows_hold_the_torque_at_every_interval_midpoint(robot, planned):
    # the rows of the option timing_midpoints, checked with the robot's whole inverse dynamics at the midpoints;
    # without them the profile of the same grid goes past a limit there (the bulge the dense check then mends)
    path = planned["3cm"].diagnostics.path
    grid = time_grid(path, 100)
    with_mid = topp_profile(robot, path, grid, ConstraintSet.TORQUE, 0.0, midpoints=True)
    ends_only = topp_profile(robot, path, grid, ConstraintSet.TORQUE, 0.0)
    assert _midpoint_torque_ratio(robot, path, grid, with_mid) <= 1.0 + MIDPOINT_ROW_TOL
    assert _midpoint_torque_ratio(robot, path, grid, ends_only) > 1.0 + 100 * MIDPOINT_ROW_TOL
    assert profile_duration_s(grid, with_mid) >= profile_duration_s(grid, ends_only)  # more rows: never faster


def test_boundary_accelerations_switch(robot, planned):
    task = planned["task"]
    off = plan_ap_plus(robot, task, ApPlusOptions(boundary_accelerations=False, dynamic_via_speeds=False))
    p_off = off.diagnostics.path
    assert np.abs(p_off.qdd(p_off.breakpoints_s)).max() < 1e-9  # E = F = 0 at every knot
    on = planned["search"].diagnostics.path
    a = on.qdd(on.breakpoints_s[1:-1])
    assert np.abs(a).max() > 1.0
    # improvement 2's accelerations are the mean of the adjoining cubics' end accelerations
    b = on.breakpoints_s
    q, v, h = on.q(b), on.qd(b), np.diff(b)
    start, end = cubic_end_accelerations(q, v, h)
    assert np.allclose(a, 0.5 * (end[:-1] + start[1:]), atol=1e-8)
    # step 6 without improvement 2 keeps E = F = 0 too (its accelerations are not variables)
    prog = plan_ap_plus(robot, task, ApPlusOptions(boundary_accelerations=False))
    assert prog.diagnostics.programme["kept"]
    p = prog.diagnostics.path
    assert np.abs(p.qdd(p.breakpoints_s)).max() < 1e-9


def test_dynamic_speeds_switch_and_gain(robot, planned):
    task = planned["task"]
    off = plan_ap_plus(robot, task, ApPlusOptions(max_deviation_m=BOUND_M, dynamic_via_speeds=False))
    d = off.diagnostics
    assert d.search_evaluations == 0
    assert d.speed_magnitudes_rad_s == d.heuristic_magnitudes_rad_s
    on = planned["3cm"].diagnostics
    assert on.search_evaluations > 0
    assert on.search_duration_s <= on.heuristic_duration_s


def test_knots_through_build_path(planned):
    # the search's path meets every knot with the magnitudes and directions the diagnostics give
    d = planned["3cm_search"].diagnostics
    path = d.path
    K = np.array(d.speed_magnitudes_rad_s)
    assert len(K) == len(d.knot_kinds) == len(path.breakpoints_s)
    assert sum(d.rectification_points) == sum(k != "via" for k in d.knot_kinds)
    v = path.qd(path.breakpoints_s)
    assert np.allclose(np.linalg.norm(v, axis=1), np.abs(K) * (np.abs(K) > 0), atol=1e-9)


def test_torque_speed_set(robot, planned):
    res = plan_ap_plus(robot, planned["task"], ApPlusOptions(constraint_set="torque+speed", **QUICK))
    rep = validate(res.trajectory, robot, planned["task"].joint_points(robot), constraint_set="torque+speed")
    assert rep.passed, rep.failures
    assert rep.peak_speed_ratio.max() <= 1.0 + 1e-9


def _random_task(robot, rng):
    lo, hi = robot.limits.q_lower_rad, robot.limits.q_upper_rad
    m = 0.1 * (hi - lo)
    qs = rng.uniform(lo + m, hi - m, (int(rng.integers(3, 6)), 6))
    pts = []
    for k, q in enumerate(qs):
        p, rpy = robot.hand_position_rpy(q)
        pts.append(ViaPoint(position_m=tuple(p), rpy_deg=tuple(rpy), command=str(rng.choice(["MOVEA", "MOVEL"])),
                            name=f"R{k + 1}"))
    task = Task(tuple(pts), name="random")
    ok = step1_shape_constraints(robot, task.with_commands("MOVEA")).rectifiable  # MOVEL only where eq. 3.17 has IK
    pts = [pts[0]] + [ViaPoint(p.position_m, p.rpy_deg, None, p.command if ok[k] else "MOVEA", p.name)
                      for k, p in enumerate(pts[1:])]
    return Task(tuple(pts), name="random")


MAX_DRAWS = 20  # random tasks drawn per seed until one that AP plans (the claim is about those)


def _plannable_task(robot, seed: int) -> Task:
    """The first of the seed's random tasks that the thesis planner plans (ap_plus's claim covers only those)."""
    rng = np.random.default_rng(seed)
    for _ in range(MAX_DRAWS):
        task = _random_task(robot, rng)
        try:
            plan_ap(robot, task, PlannerOptions(**AP_ROBUST))
            return task
        except TrajoptError:
            continue
    raise AssertionError(f"seed {seed}: AP planned none of {MAX_DRAWS} random tasks")


@pytest.mark.parametrize("seed", range(6))
def test_random_tasks_pass_without_scaling(robot, seed):
    task = _plannable_task(robot, seed)
    res = plan_ap_plus(robot, task, ApPlusOptions(max_deviation_m=0.05, **QUICK))
    rep = validate(res.trajectory, robot, task.joint_points(robot), constraint_set=res.constraint_set)
    assert rep.passed, rep.failures
    movel = np.array([c.value == "MOVEL" for c in task.commands])
    assert np.all(rep.deviation_cm[movel] <= 5.0 + 1e-9)


def test_registry_and_options(robot, planned):
    res = solve("ap_plus", robot, planned["task"], {"max_deviation_m": "0.05", "max_evaluations": "10"})
    assert res.ok and res.method == "ap_plus"
    assert res.diagnostics.max_deviation_m <= 0.05
    with pytest.raises(InvalidInputError, match="max_deviation_m"):
        ApPlusOptions(max_deviation_m=-0.01)
    with pytest.raises(InvalidInputError, match="constraint_set"):
        ApPlusOptions(constraint_set="speed+acceleration")
    with pytest.raises(InvalidInputError, match="no option"):
        solve("ap_plus", robot, planned["task"], {"max_deviation_cm": 3})


def test_suite_tasks_whose_peaks_fell_between_samples_stay_within_the_limits():
    """IRB-6 suite tasks where the search's sampled position check missed a wrist peak (joint 6 past its limit by
    0.008-0.16 deg, caught by the validator at the method boundary): the chosen path is now checked exactly."""
    from pathlib import Path

    from trajopt.bench.suite.config import SuiteConfig
    from trajopt.bench.suite.jobs import generated_tasks

    suite = SuiteConfig.from_toml(Path(__file__).resolve().parents[1] / "experiments" / "suites" / "irb6.toml")
    tasks = {t.task_id: t.task for t in generated_tasks(suite) if t.task_id in ("irb6-joint-0001", "irb6-joint-0006")}
    assert len(tasks) == 2
    robot = irb6()
    for task_id, task in tasks.items():
        res = solve("ap_plus", robot, task, {})
        assert res.ok, f"{task_id}: {res.message}"
        lo, hi = res.trajectory.position_range()
        assert np.all(lo >= robot.limits.q_lower_rad - 1e-9) and np.all(hi <= robot.limits.q_upper_rad + 1e-9)


def test_a_path_with_a_near_stop_is_infeasible_not_a_memory_blow_up(monkeypatch):
    """Reliability campaign task irb6-cart-0020 (experiments/reliability/irb6.toml), 5 cm bound: the timed path
    took 17,777 s (a near-stop), and the 1 ms check sampling of it ran out of memory (a crashed job). The timing
    now refuses it before sampling, with the duration in the message. That path is the global position fallback's;
    since step 5 also times the knot-by-knot one, the plan goes on and ends in the bound's own refusal."""
    from trajopt.bench.suite import SuiteConfig
    from trajopt.bench.suite.jobs import generated_tasks
    from trajopt.planner.plus import driver

    cfg = SuiteConfig.from_toml(Path(__file__).resolve().parents[1] / "experiments" / "reliability" / "irb6.toml")
    task = next(g.task for g in generated_tasks(cfg) if g.task_id == "irb6-cart-0020")
    refused: list[str] = []
    timed = driver._Planner.timed

    def recording(self, path):
        try:
            return timed(self, path)
        except TrajoptError as exc:
            refused.append(str(exc))
            raise

    monkeypatch.setattr(driver._Planner, "timed", recording)
    # with the rectification points' orientation interpolated along the line, as when it was found
    res = solve("ap_plus", irb6(), task, {"max_deviation_m": 0.05, "free_orientation": False})
    assert any("the time-optimal timing of the path takes 1.778e+04 s (more than 600 s)" in m for m in refused), refused
    assert res.status.value == "not_converged" and res.trajectory is None
    assert res.message.startswith("ap_plus: segment 2 (P2 -> P3) keeps the hand 19.89 cm from its line, over the 5 cm "
                                  "bound"), res.message
    monkeypatch.undo()
    # with the orientation free (the default) the same task plans within the bound: steps 1-5 (step 6, which keeps the
    # bound too, is tested on the thesis task; here its moving stage takes 10 s of the 11)
    res = solve("ap_plus", irb6(), task, {"max_deviation_m": 0.05, "knot_programme": False})
    assert res.ok and res.validation is not None and res.validation.passed, res.message
    movel = [p.command.value == "MOVEL" for p in task.points[1:]]
    assert any(movel) and all(d <= 0.05 for d, m in zip(res.diagnostics.deviation_m, movel, strict=True) if m)


POSITION_IK_TOLERANCE_M = 1e-9  # [m] as trajopt.planner.plus.deviation's stopping test


@pytest.mark.parametrize("arm", ["irb6", "ur5", "panda"])
def test_position_ik_reaches_the_point_within_the_limits_near_its_start(arm, rng):
    from trajopt.core import robots
    from trajopt.planner.plus.deviation import POSITION_IK_LIMIT_MARGIN, position_ik

    robot = getattr(robots, arm)()
    lo, hi = robot.limits.q_lower_rad, robot.limits.q_upper_rad
    margin = POSITION_IK_LIMIT_MARGIN * (hi - lo)
    reached, ratios = 0, []
    for _ in range(40):
        q_true = lo + (hi - lo) * rng.uniform(0.1, 0.9, robot.nq)
        target = robot.forward_kinematics(q_true)[:3, 3]
        assert np.array_equal(position_ik(robot, target, q_true), q_true)  # already there: not moved
        start = np.clip(q_true + rng.normal(0.0, 0.1, robot.nq), lo + margin, hi - margin)
        q = position_ik(robot, target, start)
        if q is None:
            continue
        reached += 1
        assert np.linalg.norm(robot.forward_kinematics(q)[:3, 3] - target) <= POSITION_IK_TOLERANCE_M
        assert np.all(q >= lo + margin - 1e-12) and np.all(q <= hi - margin + 1e-12)
        ratios.append(np.linalg.norm(q - start) / np.linalg.norm(q_true - start))
    assert reached >= 36, reached
    # minimum-norm steps: typically a solution nearer the start than the known one (not always: up to 3.9x near a
    # singular start; medians 0.67-0.74 over 200 draws per arm)
    assert np.median(ratios) <= 1.0, np.median(ratios)


def test_a_refinement_tightens_each_joint_by_its_measured_excess(robot, planned, monkeypatch):
    # the final timing's refinement: a joint whose dense peak is over the target gets its limits tightened by
    # that excess (aimed at MARGIN_TARGET_RATIO), the others keep theirs; the grid doubles
    import trajopt.planner.plus.timing as timing

    # step 5's path (3 cm): its own exact timing needs one refinement. Step 6's path, once this test's, needs two on
    # some runs (its programme's iterates follow MUMPS's round-off), so the fake first check would not be the only one
    path = planned["3cm_search"].diagnostics.path
    seen, real = [], timing.peak_ratios
    monkeypatch.setattr(timing, "topp_profile", lambda r, p, g, cs, m, *rows: seen.append((len(g), np.copy(m))) or
                        topp_profile(r, p, g, cs, m, *rows))
    fake = np.array([np.nan, 1.08, np.nan, np.nan, np.nan, 1.25])  # the first check: motors 2 and 6 over

    def peaks(r, t):
        torque, speed = real(r, t)
        return (np.where(np.isnan(fake), torque, fake) if len(seen) == 1 else torque), speed

    monkeypatch.setattr(timing, "peak_ratios", peaks)
    traj, info = timing.time_optimal(robot, path, ConstraintSet.TORQUE, n_grid=100, torque_margin=0.005,
                                     target_ratio=1.0)
    (n0, m0), (n1, m1) = seen[0], seen[1]
    assert n1 - 1 >= 2 * (n0 - 1) - len(path.breakpoints_s) and info.refinements == 1
    np.testing.assert_allclose(m0, 0.005, rtol=0, atol=0)
    np.testing.assert_allclose(m1[[1, 5]], 1.0 - 0.995 * timing.MARGIN_TARGET_RATIO / fake[[1, 5]], rtol=1e-12)
    assert m1[5] > m1[1] > 0.07  # the larger excess, the larger margin
    grid0 = time_grid(path, 100)  # the others: by their own excess on the first grid, or as they were
    first = real(robot, reconstruct(path, grid0, topp_profile(robot, path, grid0, ConstraintSet.TORQUE, m0)))[0]
    rest = [0, 2, 3, 4]
    expect = np.where(first[rest] > 1.0, 1.0 - 0.995 * timing.MARGIN_TARGET_RATIO / first[rest], 0.005)
    np.testing.assert_allclose(m1[rest], expect, rtol=1e-12)
    assert np.any(first[rest] > 1.0) and np.any(first[rest] <= 1.0)  # both rules were exercised
    assert info.torque_margin == pytest.approx(m1.max(), rel=1e-12)


def test_a_timing_the_refinements_cannot_bring_within_the_target_is_not_converged(robot, planned):
    """The refinements' cap is a numerical limit, not the robot's: ConvergenceError (status not_converged, exit 1),
    not InfeasibleError (which the CLI reports as a bad input). A target no refinement can reach (the margins aim
    every peak at MARGIN_TARGET_RATIO) exercises it."""
    import trajopt.planner.plus.timing as timing
    from trajopt.core.errors import ConvergenceError

    path = planned["3cm_search"].diagnostics.path
    with pytest.raises(ConvergenceError, match=rf"peak ratio \d\.\d{{4}} > 0\.5\) after {timing.MAX_REFINEMENTS} "
                                                r"refinements; raise n_grid$"):
        timing.time_optimal(robot, path, ConstraintSet.TORQUE, n_grid=50, torque_margin=0.0, target_ratio=0.5)


def test_knot_times_on_the_timed_trajectory_are_where_it_passes_the_knots(planned):
    # the final rounds of improvement 3 insert points on the timed trajectory, whose breakpoints are the timing's
    # grid (805 here), not the knots (10): each knot is found where the trajectory passes it
    from trajopt.planner.plus.deviation import KNOT_MATCH_RAD, _knot_before, knot_times_s
    from trajopt.planner.plus.path import Knots

    res = planned["3cm"]
    path, traj = res.diagnostics.path, res.trajectory
    q = path.q(path.breakpoints_s)
    n = len(q)
    is_via = np.isin(path.breakpoints_s, path.via_times_s)
    knots = Knots(q, np.zeros_like(q), np.zeros(n - 1, dtype=int), is_via, np.zeros((n, 6)))
    assert len(traj.breakpoints_s) > 10 * n
    t = knot_times_s(knots, traj)
    assert t[0] == 0.0 and t[-1] == pytest.approx(traj.duration_s, abs=1e-12) and np.all(np.diff(t) > 0)
    assert np.max(np.abs(traj.q(t) - q)) <= KNOT_MATCH_RAD
    np.testing.assert_allclose(t[is_via], traj.via_times_s, atol=1e-12)
    mids = 0.5 * (t[:-1] + t[1:])
    assert [_knot_before(knots, traj, s) for s in mids] == list(range(n - 1))
    np.testing.assert_array_equal(knot_times_s(knots, path), path.breakpoints_s)  # the nominal path: its own
