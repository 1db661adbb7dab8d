"""Property tests: seeded random feasible tasks (3-7 via points, joint-space or Cartesian), both variants."""

import numpy as np
import pytest

from trajopt.core.robots import irb6
from trajopt.core.tasks import Task, ViaPoint
from trajopt.core.validation import validate
from trajopt.planner import PlannerOptions, plan_ap, step1_shape_constraints

N_TASKS = 12
MARGIN = 0.1  # fraction of each joint range kept away from the limits when drawing via points
# rescaled to the torque limits on the planner's 1 ms samples; the validator then checks at 0.2 ms, between them
ROBUST = dict(keep_position_limits=True, rescale_torque_ratio=1.0, phase2_time_convergence=True)
FINE_STEP_S = 2e-4  # [s] validation step, 5 x finer than the rescaling's samples


@pytest.fixture(scope="module")
def robot():
    return irb6()


def random_task(robot, rng, cartesian):
    """A task inside the workspace; MOVEL only where the rectification point has an IK (else MOVEA)."""
    lo, hi = robot.limits.q_lower_rad, robot.limits.q_upper_rad
    m = MARGIN * (hi - lo)
    qs = rng.uniform(lo + m, hi - m, (int(rng.integers(3, 8)), 6))
    pts = []
    for k, q in enumerate(qs):
        cmd = str(rng.choice(["MOVEA", "MOVEL"]))
        if cartesian:
            p, rpy = robot.hand_position_rpy(q)
            pts.append(ViaPoint(position_m=tuple(p), rpy_deg=tuple(rpy), command=cmd, name=f"R{k + 1}"))
        else:
            pts.append(ViaPoint(q_rad=tuple(q), command=cmd, name=f"R{k + 1}"))
    task = Task(tuple(pts), name="random")
    for variant in ("listing", "text"):
        ok = step1_shape_constraints(robot, task.with_commands("MOVEA"), variant=variant).rectifiable
        pts = [pts[0]] + [ViaPoint(p.position_m, p.rpy_deg, p.q_rad, p.command if ok[k] else "MOVEA", p.name)
                          for k, p in enumerate(pts[1:])]
        task = Task(tuple(pts), name="random")
    return task


@pytest.mark.parametrize("variant", ["listing", "text"])
@pytest.mark.parametrize("seed", range(N_TASKS))
def test_random_tasks_converge_and_validate(robot, seed, variant):
    rng = np.random.default_rng(seed)
    task = random_task(robot, rng, cartesian=bool(seed % 2))
    res = plan_ap(robot, task, PlannerOptions(variant=variant, **ROBUST))
    q_pts = res.via_points_q
    rep = validate(res.trajectory, robot, q_pts, constraint_set=res.constraint_set, step_s=FINE_STEP_S)
    assert rep.passed, rep.failures
    d = res.diagnostics
    assert d.iterations_phase1 >= 1
    assert len(d.limiting_joints) == task.n_segments
    assert np.allclose(np.diff(res.trajectory.via_times_s), d.segment_durations_s)
    # the speed at the via points lies along step 1's joint unit velocity e_w (eq. 3.19: C = K e_w)
    shape = d.shape
    C = np.array(d.via_speeds_rad_s)  # (n_points, nq)
    for p in range(1, len(q_pts) - 1):
        ew = shape.joint_unit_velocity[p]
        assert np.allclose(C[p], (C[p] @ ew) * ew, atol=1e-12)


@pytest.mark.parametrize("seed", range(4))
def test_default_options_only_break_what_the_listing_does_not_keep(robot, seed):
    # without the robustness options the listing keeps no position limits and trusts its per-joint scaling;
    # via points, continuity and rest are kept whatever happens
    rng = np.random.default_rng(100 + seed)
    task = random_task(robot, rng, cartesian=bool(seed % 2))
    res = plan_ap(robot, task, PlannerOptions(phase2_time_convergence=True))
    rep = validate(res.trajectory, robot, res.via_points_q)
    assert all(("position limits" in f) or ("torque" in f) for f in rep.failures), rep.failures
    assert rep.via_joint_error_rad.max() < 1e-9
