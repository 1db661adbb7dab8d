"""Every registered method on URDF arms (UR5, Panda): seeded random joint-space tasks through the registry.

Each ``ok`` trajectory must visit its via points at the via times, stay within the position limits and, sampled
every millisecond, within 1 % of the motor torque limits: directly for the exact methods (TOPP-RA, convex TOPP,
CasADi), after the uniform time scaling to the torque limits for the methods that do not hold them exactly
(AP at its own 5 % convergence tolerance, ILA which has no torque limits). T* from CasADi (free path) must be
below every other method's duration on the same task. Coarse settings keep the runtime modest.

The thesis planner's step-6 loop stops when no bound changes by more than 5 %; on a 7-joint arm the bounds can
cycle (seen on a 6-point Panda task, variant text: segments 1 and 3 alternating between about 0.26/0.28 s and
0.68/1.25 s for hundreds of passes) until, past ``monotone_after_passes``, a bound may only fall; every method,
the planner included, must return ``ok`` here.
"""

import ast
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from baselines.casadi_optimal import DEFAULT_CHECKS_PER_INTERVAL
from trajopt.bench.registry import solve
from trajopt.core.robots import panda, ur5
from trajopt.core.tasks import Task, ViaPoint
from trajopt.core.validation import Tolerances, validate
from trajopt.planner.driver import uniform_torque_rescale

ROOT = Path(__file__).resolve().parents[1]
STRICT = Tolerances(torque_ratio=1.01)  # 1 % of the torque limits at 1 ms samples
SAMPLE_STEP_S = 1e-3  # [s]
VIA_TOLERANCE_RAD = 1e-9  # [rad] at the via times
DEVIATION_BOUND_M = 0.05  # [m] CasADi's deviation-bounded variant
DEVIATION_SLACK_CM = 0.05  # [cm] allowed above the bound between CasADi's check points (as tests/test_casadi.py)
AP_ACCELERATION_RAD_S2 = 5.0  # [rad/s^2] the planner's starting acceleration bounds (a URDF gives none)
AP_OPTIONS = {"initial_acceleration_rad_s2": AP_ACCELERATION_RAD_S2,
              "keep_position_limits": True}  # the listing itself does not check them
CASADI_NODES = 12  # nodes per phase: coarse, for runtime (one solve, no N -> 2N refinement)
# CasADi's default check points per interval (4) and its default dense check: a solution past a limit between them is
# slowed uniformly until it passes the validator. 8 checks held the torques within 1 % without it, at 2.4x the
# compute (panda-5 72 s against 29 s for the two CasADi rows, ur5-3 15.3 s against 8.3 s, 2026-12-18)
CASADI_CHECKS = DEFAULT_CHECKS_PER_INTERVAL
# one solve per transcription here: on CasADi's virtual machine, since compiling the Panda's stage libraries costs
# more than it saves (40 s and 52 s at -O0 for the two 8-check ones; the file took 160 s compiled)
CASADI_STAGE_CODE = "vm"
# two seeded tasks (3 and 5 points) keep the suite short; the ur5 and panda suites cover hundreds more
TASKS = {"ur5-3": ("ur5", 3, 11), "panda-5": ("panda", 5, 13)}
METHODS = {  # row -> (registry name, options, exact)
    "ap_listing": ("ap", {"variant": "listing", **AP_OPTIONS}, False),
    "ap_text": ("ap", {"variant": "text", **AP_OPTIONS}, False),
    "ila": ("ila", {"stop_at_points": True}, False),
    "toppra": ("toppra", {"n_grid": 200}, True),
    "convex_topp": ("convex_topp", {"n_grid": 200}, True),
    "casadi_free": ("casadi", {"n_nodes_per_phase": CASADI_NODES, "checks_per_interval": CASADI_CHECKS,
                               "refine": False, "stage_code": CASADI_STAGE_CODE}, True),
    "casadi_deviation": ("casadi", {"n_nodes_per_phase": CASADI_NODES, "checks_per_interval": CASADI_CHECKS,
                                    "max_deviation_m": DEVIATION_BOUND_M, "refine": False,
                                    "stage_code": CASADI_STAGE_CODE}, True),
}
ROBOTS = {"ur5": ur5, "panda": panda}
_CACHE: dict = {}


def random_joint_task(rng: np.random.Generator, robot, n_points: int) -> Task:
    """Via points drawn around the middle of the joint ranges (at most 1.2 rad away), case A commands."""
    lo, hi = robot.limits.q_lower_rad, robot.limits.q_upper_rad
    mid, span = 0.5 * (lo + hi), np.minimum(0.3 * (hi - lo), 1.2)
    pts = tuple(ViaPoint(q_rad=tuple(mid + span * rng.uniform(-1.0, 1.0, robot.nq)), command="MOVEA",
                         name=f"P{k + 1}") for k in range(n_points))
    return Task(pts, name="random", robot=robot.name)


def setup_task(task_id: str):
    """(robot, task, via points [rad]) of one task, built once per session."""
    key = ("setup", task_id)
    if key not in _CACHE:
        robot_name, n_points, seed = TASKS[task_id]
        robot = ROBOTS[robot_name]()
        task = random_joint_task(np.random.default_rng(seed), robot, n_points)
        _CACHE[key] = (robot, task, task.joint_points(robot))
    return _CACHE[key]


def results(task_id: str):
    """(robot, task, via points, {row: (Result, trajectory to check)}) of one task, computed once per session."""
    if task_id not in _CACHE:
        robot, task, via_q = setup_task(task_id)
        out = {}
        for row, (method, options, exact) in METHODS.items():
            res = solve(method, robot, task, options)
            checked = res.trajectory
            if res.ok and not exact:  # the uniform time scaling to the torque limits
                checked, _ = uniform_torque_rescale(robot, res.trajectory, 1.0)
            out[row] = (res, checked)
        _CACHE[task_id] = (robot, task, via_q, out)
    return _CACHE[task_id]


@pytest.mark.parametrize("task_id", TASKS)
def test_every_method_returns_a_valid_trajectory(task_id):
    robot, task, via_q, out = results(task_id)
    assert 3 <= len(via_q) <= 6 and via_q.shape[1] == robot.nq
    for row, (res, traj) in out.items():
        assert res.ok, f"{task_id} {row}: {res.status.value}: {res.message}"
        rep = validate(traj, robot, via_q, constraint_set="torque", step_s=SAMPLE_STEP_S, tolerances=STRICT)
        assert rep.passed, f"{task_id} {row}: {rep.failures}"
        assert np.max(rep.via_joint_error_rad) <= VIA_TOLERANCE_RAD, row
        assert np.max(rep.position_violation_rad) <= STRICT.position_rad, row
        assert np.max(rep.peak_torque_ratio) <= STRICT.torque_ratio, row
        if row == "casadi_deviation":
            assert rep.max_deviation_cm <= 100.0 * DEVIATION_BOUND_M + DEVIATION_SLACK_CM


@pytest.mark.parametrize("task_id", TASKS)
def test_time_optimum_is_below_every_other_method(task_id):
    _, _, _, out = results(task_id)
    t_star = out["casadi_free"][1].duration_s
    others = {row: traj.duration_s for row, (res, traj) in out.items() if row != "casadi_free" and res.ok}
    slower = {row: t for row, t in others.items() if not t > t_star}
    assert not slower, f"{task_id}: T* = {t_star:.4f} s is not below {slower}"
    # the path-constrained optima agree with each other (same spline, same grid)
    np.testing.assert_allclose(others["toppra"], others["convex_topp"], rtol=1e-3)


@pytest.mark.parametrize("task_id", TASKS)
@pytest.mark.parametrize("variant", ["listing", "text"])
def test_thesis_planner_with_rectification_points_on_urdf_arms(task_id, variant):
    """Case B (MOVEL): the rectification points through the numerical IK. The result is a valid trajectory, or
    the method's own verdict naming the segment or the rectification point (never a foreign exception)."""
    robot, task, via_q = setup_task(task_id)
    res = solve("ap", robot, task.with_commands("MOVEL"), {"variant": variant, **AP_OPTIONS})
    if not res.ok:
        assert res.status.value in ("infeasible", "not_converged"), res.message
        assert res.message.startswith(("segment ", "rectification point of segment ", "phase ")), res.message
        return
    assert res.diagnostics.rectified_segments, "no segment rectified: the numerical IK was not exercised"
    scaled, _ = uniform_torque_rescale(robot, res.trajectory, 1.0)
    rep = validate(scaled, robot, via_q, constraint_set="torque", step_s=SAMPLE_STEP_S, tolerances=STRICT)
    assert rep.passed, rep.failures


def test_plan_command_on_a_urdf_robot_writes_one_column_per_joint(tmp_path):
    task = tmp_path / "panda.toml"
    task.write_text('robot = "panda"\n' + "".join(
        f'[[points]]\nq_deg = {q}\ncommand = "MOVEA"\n'
        for q in ([0, 0, 0, -90, 0, 90, 45], [30, 20, 0, -100, 10, 100, 30], [60, -10, 10, -80, 0, 110, 0])))
    accel = ["--option", f"initial_acceleration_rad_s2={AP_ACCELERATION_RAD_S2}"]
    for method, extra in (("toppra", []), ("ap", accel)):
        out = tmp_path / method
        subprocess.run([sys.executable, "-m", "trajopt.cli", "plan", str(task), "--method", method, "--out", str(out),
                        *extra], check=True, capture_output=True, text=True)
        header = (out / "trajectory.csv").read_text().splitlines()[0].split(",")
        assert header == ["t"] + [f"{x}{i}" for x in "qva" for i in range(1, 8)]
        summary = json.loads((out / "summary.json").read_text())
        assert summary["status"] == "ok" and summary["method"] == method
    no_accel = subprocess.run([sys.executable, "-m", "trajopt.cli", "plan", str(task), "--method", "ap", "--out",
                               str(tmp_path / "x")], capture_output=True, text=True)
    assert no_accel.returncode != 0 and "initial_acceleration_rad_s2" in no_accel.stderr


def _irb6_names() -> set[str]:
    tree = ast.parse((ROOT / "trajopt" / "core" / "robots" / "irb6.py").read_text())
    names = {"irb6", "kinematics_irb6", "Irb6ClosedFormIK", "Irb6Geometry"}
    for node in tree.body:
        if isinstance(node, ast.Assign):
            names.update(t.id for t in node.targets if isinstance(t, ast.Name))
        elif isinstance(node, ast.FunctionDef | ast.ClassDef):
            names.add(node.name)
    return {n for n in names if not n.startswith("_")}


def test_no_method_imports_the_irb6_module_or_its_constants():
    names = _irb6_names()
    assert {"LINK_LENGTHS_M", "TAU_MAX_NM", "BLOCK_DATA_UPPER_LIMITS_RAD", "irb6"} <= names  # the check has teeth
    offenders = []
    for folder in (ROOT / "trajopt" / "planner", ROOT / "baselines"):
        for path in sorted(folder.rglob("*.py")):
            for node in ast.walk(ast.parse(path.read_text())):
                if isinstance(node, ast.Import):
                    offenders += [f"{path.name}: import {a.name}" for a in node.names if "irb6" in a.name.lower()]
                elif isinstance(node, ast.ImportFrom):
                    if "irb6" in (node.module or "").lower():
                        offenders.append(f"{path.name}: from {node.module}")
                    if "robots" in (node.module or ""):
                        offenders += [f"{path.name}: import {a.name}" for a in node.names if a.name in names]
                elif isinstance(node, ast.Constant) and node.value == "irb6":
                    offenders.append(f"{path.name}: the robot name 'irb6'")
    assert not offenders, offenders


def test_step6_limit_cycle_ends_when_bounds_may_only_fall():
    """A 4-point Panda task (seed 1), variant listing: the listing's loop cycles for its 100 passes
    (not_converged); past ``monotone_after_passes`` (50) the bounds form a decreasing sequence and the loop ends,
    at the same 5 % criterion, with a trajectory that passes the validator after the uniform scaling."""
    robot = panda()
    task = random_joint_task(np.random.default_rng(1), robot, 4)
    via_q = task.joint_points(robot)
    options = {"variant": "listing", **AP_OPTIONS}
    listing = solve("ap", robot, task, {**options, "monotone_after_passes": None})
    assert listing.status.value == "not_converged", listing.message
    assert listing.message.startswith("phase 1") and "did not converge in 100 passes" in listing.message
    res = solve("ap", robot, task, options)
    assert res.ok, res.message
    assert res.diagnostics.iterations_phase1 > 50  # it ended in the monotone passes
    scaled, _ = uniform_torque_rescale(robot, res.trajectory, 1.0)
    rep = validate(scaled, robot, via_q, constraint_set="torque", step_s=SAMPLE_STEP_S, tolerances=STRICT)
    assert rep.passed, rep.failures


# suite task panda-cart-0003 (experiments/suites/panda.toml, generator seed 82), its first four poses, rounded
PANDA_POSES = (((-0.494222, -0.291144, 0.541708), (-102.5514, -2.4506, -108.85)),
               ((0.118396, -0.350516, 0.881268), (90.0209, 22.7994, -15.704)),
               ((0.693019, -0.025001, 0.463046), (171.4922, -27.0952, 30.6227)),
               ((-0.533635, 0.749281, 0.472804), (-71.159, 83.8548, 65.4874)))
SAME_IK_TOLERANCE_RAD = 1e-9  # [rad] two runs of the same numerical IK from the same seeds (round-off of rpy)


def test_planner_takes_the_tasks_ik_solution_on_a_redundant_arm():
    """A 7-joint arm reaches a pose with many configurations. The planner's via points (its listing's IK of
    each pose) must be the task's own (the IK nearest the previous point), else a path parameterisation of the
    planner's path misses the task's via points by radians with the hand on the pose (seen: 0.49 rad at point
    3 of this task, so TOPP-RA and convex TOPP on AP's path returned validation_failed)."""
    from trajopt.planner.shape import listing_joint_points

    robot = panda()
    task = Task(tuple(ViaPoint(position_m=p, rpy_deg=r, command="MOVEA") for p, r in PANDA_POSES), name="pc3")
    via_q = task.joint_points(robot)
    # the IK without the previous point as its first seed lands elsewhere: the case the test is about
    alone = robot.inverse_kinematics(PANDA_POSES[2][0], PANDA_POSES[2][1], point_name="P3")
    assert np.max(np.abs(alone - via_q[2])) > 0.1
    np.testing.assert_allclose(listing_joint_points(robot, task), via_q, rtol=0, atol=SAME_IK_TOLERANCE_RAD)
    ap = solve("ap", robot, task, {"variant": "listing", **AP_OPTIONS})
    assert ap.ok, ap.message
    np.testing.assert_allclose(ap.via_points_q, via_q, rtol=0, atol=SAME_IK_TOLERANCE_RAD)
    retimed = solve("toppra", robot, task, {"n_grid": 200, "reference_trajectory": ap.trajectory,
                                            "reference_visits_via_points": ap.visits_via_points})
    assert retimed.ok, retimed.message
    rep = validate(retimed.trajectory, robot, via_q, constraint_set="torque", step_s=SAMPLE_STEP_S, tolerances=STRICT)
    assert rep.passed, rep.failures
