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
    with pytest.raises(InvalidInputError, match="speed margin must be in \\[0, 1\\)"):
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
