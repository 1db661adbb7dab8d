"""The method registry: one interface for every method, clear errors for unknown names and options."""

import subprocess
import sys

import pytest

from trajopt.bench.registry import METHODS, get_method, make_options, solve
from trajopt.core.errors import InvalidInputError
from trajopt.core.result import ConstraintSet, Status
from trajopt.core.robots import irb6
from trajopt.core.tasks import thesis_task

REQUIRED = {"ap", "ila", "toppra", "convex_topp", "casadi"}


def test_registry_has_every_method_with_documented_options():
    assert REQUIRED <= set(METHODS)
    for spec in METHODS.values():
        doc = spec.options_type.__doc__ or ""
        fields = [f.name for f in spec.option_fields()]
        assert "constraint_set" in fields, spec.name
        for name in fields:
            assert f"{name}:" in doc, (spec.name, name)  # every option is documented in its dataclass
        assert spec.default_options().constraint_set in spec.constraint_sets


def test_methods_command_lists_names_sets_and_defaults():
    out = subprocess.run([sys.executable, "-m", "trajopt.cli", "methods"], capture_output=True, text=True,
                         check=True).stdout
    for name in REQUIRED:
        assert f"\n{name}: " in "\n" + out
    assert "--option epsilon=0.1" in out and "--option n_grid=400" in out and "speed+acceleration" in out


def test_unknown_method_and_option_list_the_valid_ones():
    with pytest.raises(InvalidInputError, match="valid methods: ap, ap_plus, ila, toppra, convex_topp, casadi"):
        get_method("nope")
    with pytest.raises(InvalidInputError, match=r"no option 'epsilonn'.*valid options: variant, epsilon"):
        make_options("ap", {"epsilonn": 0.2})


@pytest.mark.parametrize("value,message", [("abc", "cannot read 'abc' as float"), ("nan", "not finite"),
                                           ("inf", "not finite")])
def test_option_values_are_converted_and_checked(value, message):
    with pytest.raises(InvalidInputError, match=message):
        make_options("ap", {"epsilon": value})


def test_option_conversion_from_text():
    opts = make_options("ap", {"epsilon": "0.2", "variant": "text", "constraint_set": "torque+speed",
                               "keep_position_limits": "yes", "max_iterations_phase1": "50"})
    assert (opts.epsilon, opts.variant, opts.constraint_set, opts.keep_position_limits,
            opts.max_iterations_phase1) == (0.2, "text", ConstraintSet.TORQUE_SPEED, True, 50)
    with pytest.raises(InvalidInputError, match="cannot read 2.5 as int"):
        make_options("ap", {"max_iterations_phase1": 2.5})
    with pytest.raises(InvalidInputError, match="cannot read 'maybe' as bool"):
        make_options("ap", {"keep_position_limits": "maybe"})


def test_bad_python_calls_raise_the_package_error():
    """Calls a Python user can get wrong raise InvalidInputError, not TypeError / ValueError / AttributeError."""
    from trajopt.core.tasks import Obstacle, Task, ViaPoint

    robot, task = irb6(), thesis_task()
    with pytest.raises(InvalidInputError, match="cannot read \\[0.1\\] as float"):
        make_options("ap", {"epsilon": [0.1]})
    with pytest.raises(InvalidInputError, match="cannot read \\[400\\] as int"):
        make_options("ap_plus", {"n_grid": [400]})
    with pytest.raises(InvalidInputError, match="the task must be a trajopt.core.tasks.Task"):
        solve("ap", robot, "thesis")
    with pytest.raises(InvalidInputError, match="the robot must be a trajopt robot"):
        solve("ap", None, task)
    with pytest.raises(InvalidInputError, match="unknown command 'MOVEX'; valid: MOVEA, MOVEL"):
        ViaPoint(q_rad=(0.0,) * 6, command="MOVEX")
    with pytest.raises(InvalidInputError, match="point 1 must be ViaPoint\\(...\\), got int"):
        Task((1, 2), name="x")
    with pytest.raises(InvalidInputError, match="obstacle 2 must be Obstacle\\(...\\), got str"):
        Task(task.points, obstacles=(Obstacle((1.0, 0.0, 1.0), 0.1), "ball"))
    with pytest.raises(InvalidInputError, match="speed margin must be a number in \\[0, 1\\), got -1"):
        solve("toppra", robot, task, {"speed_margin": -1.0})


def test_constraint_set_the_method_does_not_enforce_is_refused():
    with pytest.raises(InvalidInputError, match="constraint_set must be 'speed\\+acceleration'"):
        make_options("ila", {"constraint_set": "torque"})
    with pytest.raises(InvalidInputError, match="does not enforce constraint set 'speed\\+acceleration'"):
        solve("toppra", irb6(), thesis_task(), {"constraint_set": "speed+acceleration"})


def test_a_method_failure_is_a_status_not_an_exception():
    robot = irb6()
    robot.limits = robot.limits.with_torque([150.0, 20.0, 300.0, 50.0, 25.0, 25.0])  # gravity at P1 is 26 N m
    res = solve("ap", robot, thesis_task("MOVEA"))
    assert res.status is Status.INFEASIBLE and res.trajectory is None and "motor 2" in res.message
    res = solve("toppra", robot, thesis_task())
    assert res.status is Status.INFEASIBLE and res.trajectory is None and res.message


def test_planner_status_follows_what_no_time_scaling_changes():
    """The thesis planner is compared after a uniform time scaling, so its ok results are held to what no
    scaling changes. Thesis task, case A: the listing ends with motor 3 at 1.032 x its limit (scalable: ok);
    eq. 3.13 (variant text) takes joint 3 2.55 deg past its 295 deg limit (the oracle's eqfix: 297.55 deg), which
    no scaling removes: validation_failed, with the trajectory kept and still the planner's answer (planned)."""
    robot, task = irb6(), thesis_task("MOVEA")
    listing = solve("ap", robot, task, {"variant": "listing"})
    assert listing.status is Status.OK and listing.validation is not None
    assert [f.split(" ")[:2] for f in listing.validation.failures] == [["motor", "3"]]  # the torque excess only
    text = solve("ap", robot, task, {"variant": "text"})
    assert text.status is Status.VALIDATION_FAILED and text.planned and text.trajectory is not None
    assert "no uniform time scaling makes valid" in text.message
    assert "joint 3 leaves its position limits by 2.55 deg" in text.message, text.message
    assert "motor" not in text.message  # the scalable torque excess is the table's to scale, not a refusal


def test_messages_of_numpy_inputs_show_plain_numbers():
    """Arrays and numpy scalars given from Python come back as plain numbers, on one line."""
    import numpy as np

    from trajopt.core.tasks import Obstacle, ViaPoint

    cases = [(lambda: ViaPoint(q_rad=np.full(6, np.nan)), "got [nan, nan, nan, nan, nan, nan]"),
             (lambda: ViaPoint(q_rad=np.zeros((2, 3))), "got an array of shape (2, 3)"),
             (lambda: ViaPoint(q_rad=np.float64(5.0)), "got 5"),
             (lambda: ViaPoint(q_rad=("a",) * 6), "q_rad must be a finite vector"),
             (lambda: Obstacle(np.zeros(3), np.float64(-1.0)), "radius_m must be a finite distance > 0 [m], got -1"),
             (lambda: ViaPoint(position_m=np.array([1.0, 2.0]), rpy_deg=(0, 0, 0)), "via point: position_m")]
    for make, needle in cases:
        with pytest.raises(InvalidInputError) as exc:
            make()
        msg = str(exc.value)
        assert needle in msg and "\n" not in msg and "array(" not in msg and "np.float64" not in msg, msg


ODD_OPTION_VALUES = ["0", "-1", "1", "1e308", "nan", "inf", "-inf", "", " ", "true", "none", "abc", "1,2", "[1, 2]",
                     "100000000000000000000", "-0", "0x10", "\x00", "x" * 300, 0, -1, 1.5, float("nan"),
                     float("inf"), True, None, [1, 2], [], {}, (1,), 10**30, -10**30]


@pytest.mark.parametrize("name", sorted(METHODS))
def test_any_value_of_any_option_is_accepted_or_refused_with_the_package_error(name):
    """Every option of every method with odd text and Python values: the options are built or InvalidInputError
    says why (before this test, ``fixed_durations_s="-1"`` raised ValueError and ``fixed_durations_s=0`` TypeError)."""
    spec = METHODS[name]
    for field in spec.option_fields():
        for value in ODD_OPTION_VALUES:
            try:
                spec.make_options({field.name: value})
            except InvalidInputError as exc:
                assert "\n" not in str(exc) and len(str(exc)) < 600, (field.name, value, str(exc))


def _options_classes():
    from baselines.methods import CasadiOptions, IlaOptions, ToppOptions
    from trajopt.planner import PlannerOptions
    from trajopt.planner.plus import ApPlusOptions

    return PlannerOptions, ApPlusOptions, IlaOptions, ToppOptions, CasadiOptions


# (options class name, field, value, the message) of options dataclasses built in Python: each raised a TypeError or
# ValueError of its own range check (text compared with a number), or was taken ("no" as true)
BAD_OPTION_FIELDS = [
    ("PlannerOptions", "epsilon", "0.1", "PlannerOptions: option epsilon must be a number, got the text '0.1'"),
    ("PlannerOptions", "epsilon", None, "option epsilon must be a number, got None"),
    ("PlannerOptions", "tolerance", [0.05], r"option tolerance must be a number, got \[0.05\]"),
    ("PlannerOptions", "jerk_max_rad_s3", "x", "option jerk_max_rad_s3 must be a number or None, got the text 'x'"),
    ("PlannerOptions", "max_iterations_phase1", 2.5, "option max_iterations_phase1 must be an integer, got 2.5"),
    ("PlannerOptions", "keep_position_limits", "no", "option keep_position_limits must be true or false"),
    ("ApPlusOptions", "n_grid", None, "ApPlusOptions: option n_grid must be an integer, got None"),
    ("IlaOptions", "t_acc_s", "x", "IlaOptions: option t_acc_s must be a number, got the text 'x'"),
    ("ToppOptions", "n_grid", "400", "ToppOptions: option n_grid must be an integer, got the text '400'"),
    ("ToppOptions", "reference_trajectory", "abc",
     "option reference_trajectory must be a trajopt.core.trajectory.Trajectory or None, got the text 'abc'"),
    ("CasadiOptions", "warm_start", 5, "option warm_start must be a trajopt.core.trajectory.Trajectory or None, got 5"),
    ("CasadiOptions", "verify_rounds", None, "option verify_rounds must be an integer, got None"),
]


@pytest.mark.parametrize("cls,field,value,message", BAD_OPTION_FIELDS, ids=lambda x: str(x)[:24])
def test_options_built_in_python_refuse_a_value_of_the_wrong_type(cls, field, value, message):
    options_type = {c.__name__: c for c in _options_classes()}[cls]
    with pytest.raises(InvalidInputError, match=message):
        options_type(**{field: value})


def test_numpy_scalars_in_options_become_plain_numbers_before_any_message_shows_them():
    import numpy as np

    from trajopt.planner import PlannerOptions
    from trajopt.planner.plus import ApPlusOptions

    opts = PlannerOptions(epsilon=np.float64(0.2), max_iterations_phase1=np.int64(5), keep_position_limits=np.bool_(1))
    plain = (opts.epsilon, opts.max_iterations_phase1, opts.keep_position_limits)
    assert [type(x) for x in plain] == [float, int, bool]
    with pytest.raises(InvalidInputError, match=r"jerk_max_rad_s3 must be > 0 or None, got -1$"):
        PlannerOptions(jerk_max_rad_s3=np.float64(-1.0))
    with pytest.raises(InvalidInputError, match=r"n_grid must be >= 10, got 5$"):
        ApPlusOptions(n_grid=np.int64(5))
    with pytest.raises(InvalidInputError, match=r"programme_bound_fraction must be in \(0, 1\], got 2$"):
        ApPlusOptions(programme_bound_fraction=np.float64(2.0))


def test_object_options_are_checked_against_the_robot_before_a_solve():
    import numpy as np

    from trajopt.core.trajectory import Trajectory

    robot, task = irb6(), thesis_task()
    three_joints = Trajectory([0.0, 1.0], np.zeros((1, 3, 2)) + [0.0, 0.1], [0.0, 1.0])
    with pytest.raises(InvalidInputError, match="reference_trajectory has 3 joints, the robot irb6 has 6"):
        solve("toppra", robot, task, {"reference_trajectory": three_joints})
    with pytest.raises(InvalidInputError, match=r"added_point_q_rad \[rad\] must have 6 values, got shape \(5,\)"):
        solve("ila", robot, task, {"added_point": "given", "added_point_q_rad": [0.0] * 5})
    with pytest.raises(InvalidInputError, match="via_velocities_rad_s must be an array of shape \\(4, 6\\)"):
        solve("casadi", robot, task, {"via_velocities_rad_s": "abc", "refine": False})
    with pytest.raises(InvalidInputError, match="via point 1, joint 1 is not finite \\(nan\\)"):
        solve("casadi", robot, task, {"via_velocities_rad_s": np.full((4, 6), np.nan), "refine": False})
    with pytest.raises(InvalidInputError, match="unknown method \\['ap'\\]; valid methods"):
        solve(["ap"], robot, task)


def test_robots_refuse_non_finite_or_negative_gravity_and_payload_and_validate_fails_a_nan_torque():
    import numpy as np

    from trajopt.core.robots import make_robot, ur5
    from trajopt.core.validation import validate

    for kwargs, message in (({"gravity_m_s2": float("nan")}, "gravity_m_s2 must be a number in \\[0, 1000\\]"),
                            ({"gravity_m_s2": -9.8}, "got -9.8"), ({"payload_kg": -5.0}, "payload_kg must be a mass"),
                            ({"payload_kg": float("inf")}, "got inf")):
        with pytest.raises(InvalidInputError, match=message):
            irb6(**kwargs)
    with pytest.raises(InvalidInputError, match="unknown robot a list"):
        make_robot(["ur5"])
    with pytest.raises(InvalidInputError, match="ik_solver must be an IK solver"):
        ur5(ik_solver="foo")
    # a model whose dynamics give NaN (its gravity set by hand, past the factory's check): the validator fails it
    import pinocchio as pin

    task = thesis_task("MOVEA")
    res = solve("toppra", irb6(), task)
    robot = irb6()
    robot.model.gravity = pin.Motion(np.array([0.0, 0.0, np.nan]), np.zeros(3))
    rep = validate(res.trajectory, robot, res.via_points_q, constraint_set=res.constraint_set)
    assert not rep.passed and "torque reaches nan x its limit" in rep.failures[0]


def test_robot_batch_calls_refuse_non_finite_and_ill_formed_samples():
    import numpy as np

    robot = irb6()
    Q = np.zeros((3, 6))
    bad = Q.copy()
    bad[1, 2] = np.nan
    for call in (lambda: robot.hand_positions(bad), lambda: robot.gravity_torque_batch(bad),
                 lambda: robot.inverse_dynamics_batch(Q, bad, Q),
                 lambda: robot.path_torque_coefficients_batch(Q, Q, bad)):
        with pytest.raises(InvalidInputError, match="sample 2 is not finite"):
            call()
    with pytest.raises(InvalidInputError, match="must be numbers of shape"):
        robot.hand_positions("abc")
    with pytest.raises(InvalidInputError, match="give the speeds V and the accelerations A"):
        robot.inverse_dynamics_batch(Q, None, Q)
    with pytest.raises(InvalidInputError, match="q must have 6 values"):
        robot.mechanical_energy(np.zeros(5), np.zeros(5))
    with pytest.raises(InvalidInputError, match="q must be finite"):
        robot.motor_angles(np.full(6, np.nan))
    with pytest.raises(InvalidInputError, match="q must be 6 real numbers"):  # the imaginary part was dropped
        robot.forward_kinematics(np.zeros(6) + 1j)
    with pytest.raises(InvalidInputError, match="Q must be numbers of shape"):
        robot.hand_positions(Q + 1j)


def test_paths_trajectories_and_csv_files_refuse_what_they_cannot_hold(tmp_path):
    import numpy as np

    from baselines.path import JointPath
    from baselines.topp import retime_path
    from trajopt.core.tasks import Obstacle
    from trajopt.core.trajectory import Trajectory, read_csv
    from trajopt.core.validation import feasible_duration_s, validate

    robot, task = irb6(), thesis_task("MOVEA")
    P = task.joint_points(robot)
    path = JointPath.cubic_spline(P)
    res = solve("toppra", robot, task)
    cases = [
        (lambda: retime_path(robot, path, constraint_set="speed+acceleration"), "TOPP keeps the torque limits"),
        (lambda: retime_path(robot, path, constraint_set="torque", n_grid=None), "n_grid must be an integer"),
        (lambda: retime_path(robot, path, constraint_set="torque", n_grid=float("nan")), "got nan"),
        (lambda: retime_path(robot, path, constraint_set="torque", speed_margin="x"), "speed margin must be a number"),
        (lambda: retime_path(robot, P, constraint_set="torque"), "the path must be a baselines.path.JointPath"),
        (lambda: retime_path(robot, JointPath.cubic_spline(P[:, :3]), constraint_set="torque"),
         "the path has 3 joints, the robot irb6 has 6"),
        (lambda: JointPath.cubic_spline(P, bc_type="bogus"), "bc_type must be one of natural, clamped"),
        (lambda: JointPath.cubic_spline("abc"), "need an \\(n_points >= 2, n\\) array of joint points"),
        (lambda: JointPath.limit_aware_spline(P, None), "limits must be a robot's joint limits"),
        (lambda: JointPath.from_trajectory(None), "need a trajopt.core.trajectory.Trajectory"),
        (lambda: validate(res.trajectory, robot, P, obstacles=[(1, 0, 1)]), "obstacle 1 must be a trajopt"),
        (lambda: validate(res.trajectory, robot, P, obstacles=5), "obstacles must be a sequence"),
        (lambda: feasible_duration_s(res.trajectory, robot, constraint_set="torque", report="x"),
         "report must be the ValidationReport"),
        (lambda: feasible_duration_s(None, robot, constraint_set="torque"), "expected a Trajectory"),
        (lambda: res.trajectory.time_scaled("2"), "time-scaling factor must be finite and > 0, got the text '2'"),
        (lambda: res.trajectory.to_csv(tmp_path), "is a folder; give a file name"),
        (lambda: read_csv(None), "the path must be a file name, got None"),
        (lambda: Trajectory([0.0, 1.0], np.zeros((1, 6, 2)), [0.0, 1.0], joint_names=("a", "b")),
         "joint_names must be 6 names, one per joint, got 2"),
        (lambda: Trajectory([0.0, 0.1 + 0.2, 0.1 + 0.2], np.zeros((2, 6, 2)), [0.0, 0.3]),
         "breakpoints must increase strictly \\(piece 2: 0.3 -> 0.3 s\\)"),
        (lambda: Obstacle((1.0, 0.0, 1.0), "0.1"), "radius_m must be a finite distance > 0 \\[m\\], got the text"),
    ]
    for call, message in cases:
        with pytest.raises(InvalidInputError, match=message):
            call()
    assert Obstacle((1.0, 0.0, 1.0), np.float32(0.5)).radius_m == 0.5  # a numpy float is a distance
    csv = tmp_path / "t.csv"
    res.trajectory.to_csv(csv)
    lines = csv.read_text().splitlines()
    (tmp_path / "nan.csv").write_text("\n".join(lines[:3] + [lines[3].replace(lines[3].split(",")[2], "nan", 1)]))
    with pytest.raises(InvalidInputError, match="sample 3, column q2 is not finite \\(nan\\)"):
        read_csv(tmp_path / "nan.csv")
    (tmp_path / "back.csv").write_text("\n".join([lines[0], lines[2], lines[1]]))
    with pytest.raises(InvalidInputError, match="the times must increase: sample 2 is at 0 s, after 0.001 s"):
        read_csv(tmp_path / "back.csv")


def test_commands_are_read_whatever_their_case_as_in_a_task_file():
    from trajopt.core.tasks import Command, ViaPoint

    assert thesis_task("movel").commands == thesis_task("MOVEL").commands
    assert ViaPoint(q_rad=(0.0,) * 6, command=" movea").command is Command.MOVEA
    with pytest.raises(InvalidInputError, match="unknown command 'MOVEX'"):
        Command("MOVEX")
