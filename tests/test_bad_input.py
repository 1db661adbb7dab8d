"""Malformed input: every bad task file or option gives exit code 2 and one line naming the value, no traceback."""

import math
import os
import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from trajopt.cli import main
from trajopt.core.errors import InvalidInputError, TrajoptError
from trajopt.core.robots import irb6
from trajopt.core.tasks import load_task

GOOD = 'q_deg = [0.0, 97.5, 234.7, 72.75, -90.0, 90.0]'
GOOD2 = 'q_deg = [20.0, 90.0, 260.0, 60.0, -90.0, 90.0]'
MAX_LINE = 400  # trajopt.cli.MAX_MESSAGE_CHARS


def _two(first: str, second: str = GOOD2, top: str = 'robot = "irb6"\n') -> str:
    return f"{top}[[points]]\n{first}\n[[points]]\n{second}\n"


CASES = {  # name: (task file text or None, extra CLI arguments, what the one error line must contain)
    "q_deg string": (_two('q_deg = "abc"'), [], "q_deg must be a list of joint numbers, got 'abc'"),
    "position_m string": (_two('position_m = "x"\nrpy_deg = [0, 135, 0]'), [], "position_m must be a list"),
    "q_deg scalar": (_two("q_deg = 5.0"), [], "got 5"),
    "points not tables": ('points = [1, 2]\n', [], "each point is a [[points]] table"),
    "string inside q_deg": (_two('q_deg = [0.0, "97.5", 234.7, 72.75, -90.0, 90.0]'), [], "got '97.5'"),
    "bool inside q_deg": (_two("q_deg = [0.0, true, 234.7, 72.75, -90.0, 90.0]"), [], "got true"),
    "q_deg and q_rad": (_two(GOOD + "\nq_rad = [0, 1.7, 4.1, 1.27, -1.57, 1.57]"), [], "q_deg and q_rad"),
    "unknown top key": (_two(GOOD, top='robot = "irb6"\nspeed = 3\n'), [], "unknown key 'speed'"),
    "unknown point key": (_two(GOOD + "\nqdeg = [1]"), [], "unknown key 'qdeg'"),
    "nan in q_deg": (_two("q_deg = [0.0, nan, 234.7, 72.75, -90.0, 90.0]"), [], "q_deg holds nan"),
    "inf in position": (_two("position_m = [inf, 0, 1]\nrpy_deg = [0, 135, 0]"), [], "position_m holds inf"),
    "huge number": (_two("q_deg = [1e308, 97.5, 234.7, 72.75, -90.0, 90.0]"), [], "holds 1e+308"),
    "q_deg too short": (_two("q_deg = [0.0, 97.5, 234.7]"), [], "q_deg has 3 values; robot 'irb6' has 6 joints"),
    "position wrong length": (_two("position_m = [0.7, 0.0]\nrpy_deg = [0, 135, 0]"), [], "must have 3 values"),
    "missing rpy": (_two("position_m = [0.7, 0.0, 0.8]"), [], "missing rpy_deg"),
    "empty point": (_two("name = 'A'"), [], "missing q_deg or position_m"),
    "unknown robot": (_two(GOOD, top='robot = "kuka"\n'), [], "unknown robot 'kuka'"),
    "robot not text": (_two(GOOD, top="robot = 3\n"), [], "robot must be text, got 3"),
    "unknown command": (_two(GOOD, GOOD2 + '\ncommand = "MOVEX"'), [], "unknown command 'MOVEX'"),
    "command not text": (_two(GOOD, GOOD2 + "\ncommand = 1"), [], "unknown command 1"),
    "one point": ('[[points]]\n' + GOOD + "\n", [], "1 point(s); a task needs at least two"),
    "no points": ('robot = "irb6"\n', [], "no [[points]] tables"),
    "empty file": ("", [], "is empty"),
    "toml syntax": ("[[points]\nq_deg = [1\n", [], "is not valid TOML"),
    "out of limits": (_two("q_deg = [175.0, 97.5, 234.7, 72.75, -90.0, 90.0]"), [], "175.00 deg is outside"),
    "identical points": (_two(GOOD, 'q_deg = [0.000001, 97.5, 234.7, 72.75, -90.0, 90.0]'), [], "identical"),
    "unreachable pose": (_two("position_m = [5.0, 0.0, 0.8]\nrpy_deg = [0, 135, 0]"), [], "point 1"),
    "unknown method": (_two(GOOD), ["--method", "nope"], "unknown method 'nope'; valid methods: ap"),
    "option of another method": (_two(GOOD), ["--method", "ila", "--epsilon", "nan"],
                                 "--epsilon is an option of ap, ap_plus; method 'ila' has none"),
    "tolerance for toppra": (_two(GOOD), ["--method", "toppra", "--tolerance", "nan"],
                             "--tolerance is an option of ap; method 'toppra' has none"),
    "epsilon out of range": (_two(GOOD), ["--epsilon", "1.5"], "epsilon must be in [0, 1]"),
    "epsilon nan": (_two(GOOD), ["--epsilon", "nan"], "not finite"),
    "option without value": (_two(GOOD), ["-o", "variant"], "--option expects KEY=VALUE"),
    "option given twice": (_two(GOOD), ["-o", "epsilon=0.1", "-o", "epsilon=0.2"],
                           "option 'epsilon' is given twice (-o epsilon=0.1 and -o epsilon=0.2); give it once"),
    "option and its flag": (_two(GOOD), ["--epsilon", "0.2", "-o", "epsilon=0.3"],
                            "option 'epsilon' is given twice (-o epsilon=0.3 and --epsilon 0.2)"),
    "two constraint sets": (_two(GOOD), ["--constraint-set", "torque", "--keep-speed-limits"],
                            "option 'constraint_set' is given twice (--constraint-set torque and --keep-speed-limits)"),
    "option wrong type": (_two(GOOD), ["-o", "max_iterations_phase1=many"], "cannot read 'many' as int"),
    "empty out": (_two(GOOD), ["--out", ""], "--out: give an output folder"),
    "spline end condition unknown": (_two(GOOD), ["--method", "toppra", "-o", "bc_type=x"],
                                     "bc_type must be one of natural, clamped"),
    "grid of one interval": (_two(GOOD), ["--method", "toppra", "-o", "n_grid=1"],
                             "n_grid must be an integer in [10, 100000]"),
    "grid of 1e8 intervals": (_two(GOOD), ["--method", "convex_topp", "-o", "n_grid=100000000"],
                              "n_grid must be an integer in [10, 100000]"),
    "programme of 1e5 samples": (_two(GOOD), ["--method", "ap_plus", "-o", "programme_samples=100000"],
                                 "programme_samples must be <= 200"),
    "1e5 nodes per phase": (_two(GOOD), ["--method", "casadi", "-o", "n_nodes_per_phase=100000"],
                            "n_nodes_per_phase must be an integer in [2, 1000]"),
    "1000 checks per interval": (_two(GOOD), ["--method", "casadi", "-o", "checks_per_interval=1000"],
                                 "checks_per_interval must be an integer in [1, 32]"),
    "tolerance of 1e-9 (billions of step-6 samples)": (_two(GOOD), ["--tolerance", "1e-9"],
                                                       "tolerance must be in [0.0001, 1)"),
    "initial speed 1e308": (_two(GOOD), ["-o", "initial_speed_rad_s=1e308"],
                            "initial_speed_rad_s must be a value in [0.001, 10000], got 1e+308"),
    "deviation bound of 1 km": (_two(GOOD), ["--method", "ap_plus", "--max-deviation-cm", "1e5"],
                                "--max-deviation-cm must be a distance in (0, 10000] cm, got 100000"),
    "ILA blend of 1e308 s": (_two(GOOD), ["--method", "ila", "-o", "t_acc_s=1e308"],
                             "t_acc_s must be a time in [0.001, 10000] s (Table A.5: 0.2 s), got 1e+308"),
    "zero speed limit for ila": (_two(GOOD), ["--method", "ila", "-o", "qd_max_rad_s=0"],
                                 "qd_max_rad_s: the speed limit of joint 1 must be finite and >= 0.001 rad/s, got 0"),
    "gravity above the torque limit": (_two(GOOD, top='urdf = "weak.urdf"\nend_effector = "tool0"\n'),
                                       ["--method", "toppra"], "gravity"),
    "URDF mass not a number": (_two(GOOD, top='urdf = "nan_mass.urdf"\nend_effector = "tool0"\n'), [],
                               'nan_mass.urdf: link "base_link": <mass value="nan"> is not a finite number'),
    # the thirty-second session's campaign (the plan command, its options, obstacles, URDFs)
    "obstacles as one table": (_two(GOOD) + "[obstacles]\ncenter_m = [1.0, 0.0, 1.0]\nradius_m = 0.1\n", [],
                               "got one [obstacles] table: write [[obstacles]], with double brackets"),
    "reference trajectory as text": (_two(GOOD), ["--method", "toppra", "-o", "reference_trajectory=abc"],
                                     "option reference_trajectory must be a trajopt.core.trajectory.Trajectory or "
                                     "None, got the text 'abc'"),
    "reference_visits without a reference": (_two(GOOD), ["--method", "toppra", "-o",
                                                          "reference_visits_via_points=false"],
                                             "reference_visits_via_points = false describes a reference_trajectory"),
    "ila added point as text": (_two(GOOD), ["--method", "ila", "-o", "added_point=given", "-o",
                                             "added_point_q_rad=abc"],
                                "ILA: added_point_q_rad [rad] must be 6 real numbers, got 'abc'"),
    "initial speed 1e-300": (_two(GOOD), ["-o", "initial_speed_rad_s=1e-300"],
                             "initial_speed_rad_s must be a value in [0.001, 10000], got 1e-300"),
    "fixed duration 1e300": (_two(GOOD), ["-o", "fixed_durations_s=1e300"],
                             "fixed_durations_s must be durations in [0.001, 10000] s, one per segment, got [1e+300]"),
    "deviation bound for ap": (_two(GOOD), ["--max-deviation-cm", "3"],
                               "--max-deviation-cm is an option of ap_plus, casadi; method 'ap' has none"),
    "unreachable pose names the file": (_two("position_m = [5.0, 0.0, 0.85]\nrpy_deg = [0.0, 135.0, 0.0]"), [],
                                        "task.toml: point 1: position [5.0, 0.0, 0.85] m is out of reach"),
    "URDF effort zero": (_two(GOOD, top='urdf = "zero_effort.urdf"\nend_effector = "tool0"\n'), [],
                         "zero_effort.urdf: joint 1 (shoulder_pan_joint): its <limit effort> is 0, not a finite "
                         "positive limit"),
    "URDF effort negative": (_two(GOOD, top='urdf = "negative_effort.urdf"\nend_effector = "tool0"\n'), [],
                             'negative_effort.urdf: joint "shoulder_pan_joint": <limit effort="-5"> is negative'),
    "branching URDF": ('urdf = "branch.urdf"\nend_effector = "tool"\n[[points]]\nq_deg = [0, 10, 20, 0]\n'
                       '[[points]]\nq_deg = [30, 40, 50, 10]\n', [],
                       "branch.urdf: joint jside not on the chain from the base to 'tool': a serial arm is planned"),
}


@pytest.fixture()
def weak_ur5(tmp_path):
    from trajopt.core.robots import example_robot_data_urdf

    text = example_robot_data_urdf("ur_description/urdf/ur5_robot.urdf").read_text()
    text = re.sub(r'effort="[0-9.]+"', 'effort="1.0"', text)  # 1 N m: far below gravity on the shoulder
    (tmp_path / "weak.urdf").write_text(text)
    # urdfdom would drop the link's inertia (one line on stderr) and go on with a massless link
    (tmp_path / "nan_mass.urdf").write_text(re.sub(r'<mass value="[0-9.]+"', '<mass value="nan"', text, count=1))
    (tmp_path / "zero_effort.urdf").write_text(re.sub(r'effort="[0-9.]+"', 'effort="0"', text, count=1))
    (tmp_path / "negative_effort.urdf").write_text(re.sub(r'effort="[0-9.]+"', 'effort="-5"', text, count=1))
    (tmp_path / "branch.urdf").write_text((Path(__file__).parent / "data" / "branch.urdf").read_text())


@pytest.mark.parametrize("name", sorted(CASES))
def test_malformed_input_is_one_clear_line(tmp_path, capsys, weak_ur5, name):
    text, extra, expected = CASES[name]
    task = tmp_path / "task.toml"
    task.write_text(text)
    if name == "gravity above the torque limit":
        task.write_text(text.replace(GOOD, "q_deg = [0, -90, 90, -90, -90, 0]").replace(
            GOOD2, "q_deg = [30, -60, 60, -90, -90, 10]"))
    args = ["plan", str(task), "--out", str(tmp_path / "out"), *extra]
    if "--out" in extra:
        args = ["plan", str(task), *extra]
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert "Traceback" not in err and len(err.splitlines()) == 1, err
    assert err.startswith("trajopt: error: ") and len(err) <= MAX_LINE + 20
    assert expected in err, err
    assert "np.float64" not in err and "array(" not in err


@pytest.mark.parametrize("kind", ["binary", "not utf-8", "folder", "missing"])
def test_unreadable_task_files(tmp_path, capsys, kind):
    path = tmp_path / "task.toml"
    if kind == "binary":
        path.write_bytes(b"\x00\x01\x02 points")
    elif kind == "not utf-8":
        path.write_bytes(_two(GOOD).encode() + b"# caf\xe9\n")
    elif kind == "folder":
        path.mkdir()
    assert main(["plan", str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and {"binary": "binary file", "not utf-8": "not UTF-8",
                                           "folder": "is a folder", "missing": "does not exist"}[kind] in err


@pytest.mark.parametrize("where", ["file", "under a file"])
def test_out_blocked_by_a_file(tmp_path, capsys, where):
    task = tmp_path / "task.toml"
    task.write_text(_two(GOOD))
    blocker = tmp_path / "blocker"
    blocker.write_text("")
    out = blocker if where == "file" else blocker / "sub"
    assert main(["plan", str(task), "--out", str(out)]) == 2
    assert "is a file, not a folder" in capsys.readouterr().err
    assert main(["reproduce", "--out", str(out), "--rows", "ila_a"]) == 2


@pytest.mark.parametrize("workers", ["0", "-2", "65"])
def test_reproduce_refuses_a_bad_number_of_workers(tmp_path, capsys, workers):
    assert main(["reproduce", "--out", str(tmp_path / "out"), "--rows", "ila_a", "--workers", workers]) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"trajopt: error: --workers must be a number of processes in [1, 64], got {workers}"
    assert not (tmp_path / "out").exists()


def test_a_long_task_that_fails_says_so_in_one_short_line(tmp_path, capsys):
    import numpy as np

    rng = np.random.default_rng(0)
    robot = irb6()
    lo, hi = robot.limits.q_lower_rad, robot.limits.q_upper_rad
    qs = rng.uniform(lo + 0.1 * (hi - lo), hi - 0.1 * (hi - lo), (200, 6))
    text = "".join("[[points]]\nq_deg = [" + ", ".join(f"{math.degrees(x):.4f}" for x in q) + "]\n" for q in qs)
    task = tmp_path / "long.toml"
    task.write_text(text)
    code = main(["plan", str(task), "--method", "ila", "--out", str(tmp_path / "o")])
    out = capsys.readouterr()
    assert code in (0, 3) and "Traceback" not in out.err
    assert all(len(line) <= 2000 for line in out.out.splitlines())


# ----------------------------------------------------------------------------- fuzzing the task loader
numbers = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**6, 10**6))
values = st.one_of(numbers, st.text(max_size=5), st.booleans(), st.lists(numbers, max_size=8),
                   st.lists(st.one_of(numbers, st.text(max_size=3), st.booleans()), max_size=7))
keys = st.sampled_from(["q_deg", "q_rad", "position_m", "rpy_deg", "command", "name", "speed"])
obstacle_keys = st.sampled_from(["center_m", "radius_m", "name", "colour"])


def _toml(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "nan" if v != v else ("inf" if v == math.inf else "-inf" if v == -math.inf else repr(v))
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'
    return "[" + ", ".join(_toml(x) for x in v) + "]"


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(points=st.lists(st.dictionaries(keys, values, max_size=4), max_size=4),
       robot=st.sampled_from(["irb6", "ur5", "kuka", ""]),
       obstacles=st.lists(st.dictionaries(obstacle_keys, values, max_size=3), max_size=2))
def test_fuzzed_task_files_load_or_raise_the_package_error(tmp_path, points, robot, obstacles):
    text = (f'robot = "{robot}"\n' if robot else "") + "".join(
        "[[points]]\n" + "".join(f"{k} = {_toml(v)}\n" for k, v in p.items()) for p in points) + "".join(
        "[[obstacles]]\n" + "".join(f"{k} = {_toml(v)}\n" for k, v in o.items()) for o in obstacles)
    path = tmp_path / "fuzz.toml"
    path.write_text(text)
    try:
        task = load_task(path)
        robot_model = task.build_robot()
        task.joint_points(robot_model)
        task.check_obstacles(robot_model)
    except TrajoptError as exc:
        message = str(exc)
        assert "\n" not in message and "Traceback" not in message and len(message) < 600, message


@pytest.mark.parametrize("option", ["gap_target=0", "verify_rounds=-1", "hessian=x", "max_nodes_per_phase=5"])
def test_casadi_options_are_refused_before_the_plan_starts(tmp_path, capsys, option):
    """The transcription's and the refinement's checks run when the options are made: no "planning with" line."""
    task = tmp_path / "task.toml"
    task.write_text(_two(GOOD))
    assert main(["plan", str(task), "--out", str(tmp_path / "out"), "--method", "casadi", "-o", option]) == 2
    out, err = capsys.readouterr()
    assert "planning with" not in out and len(err.strip().splitlines()) == 1 and option.split("=")[0] in err, err


@pytest.mark.parametrize("method, options, needle", [
    ("ap_plus", ["knot_programme=false", "knot_refinements=2"],
     "knot_refinements = 2 has no effect unless knot_programme = true and dynamic_via_speeds = true"),
    ("ap_plus", ["dynamic_via_speeds=false", "movel_midpoints=true"], "movel_midpoints = true has no effect unless"),
    ("ap_plus", ["dynamic_via_speeds=false", "max_evaluations=5"], "max_evaluations = 5 has no effect unless"),
    ("ap_plus", ["free_rectification_points=false", "free_midpoints=false", "fixed_stage=fallback"],
     "fixed_stage = 'fallback' has no effect unless free_rectification_points, free_midpoints or movel_midpoints"),
    ("ap_plus", ["rectification_offset=0.2"], "rectification_offset = 0.2 has no effect unless max_deviation_m"),
    ("toppra", ["speed_margin=0.1"], "speed_margin = 0.1 has no effect unless constraint_set = 'torque+speed'"),
    ("toppra", ["interpolant=pchip", "bc_type=clamped"], "bc_type = 'clamped' has no effect unless interpolant"),
    ("convex_topp", ["speed_margin=0.1"], "speed_margin = 0.1 has no effect unless"),
    ("casadi", ["refine=false", "gap_target=0.01"], "gap_target = 0.01 has no effect unless refine = true"),
    # named on the command line at its default value: refused too (the class alone cannot tell it was named)
    ("ap_plus", ["dynamic_via_speeds=false", "knot_programme=true"],
     "knot_programme = true has no effect unless dynamic_via_speeds = true"),
    ("casadi", ["refine=false", "gap_target=0.002"], "gap_target = 0.002 has no effect unless refine = true"),
])
def test_an_option_that_would_have_no_effect_is_refused(tmp_path, capsys, method, options, needle):
    """An option set where another switches off what it acts on was silently ignored; switching off what is
    already off is accepted (the ablation rows)."""
    task = tmp_path / "task.toml"
    task.write_text(_two(GOOD))
    args = ["plan", str(task), "--out", str(tmp_path / "out"), "--method", method]
    assert main([*args, *(a for o in options for a in ("-o", o))]) == 2
    out, err = capsys.readouterr()
    assert "planning with" not in out and len(err.strip().splitlines()) == 1 and needle in err, err
    assert not (tmp_path / "out").exists()


def test_warm_first_solve_without_a_warm_start_is_refused_when_the_plan_starts(tmp_path, capsys):
    """Checked at the run, not with the options: a suite entry's use = "warm_start" brings the warm start then."""
    task = tmp_path / "task.toml"
    task.write_text(_two(GOOD))
    assert main(["plan", str(task), "--out", str(tmp_path / "out"), "--method", "casadi", "-o",
                 "warm_first_solve=true"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("trajopt: error: casadi: warm_first_solve = true needs a warm_start") and err.count("\n") == 1


def test_switching_off_what_is_already_off_is_accepted():
    from baselines.methods import ToppOptions
    from trajopt.planner.plus import ApPlusOptions

    ApPlusOptions(knot_programme=False, free_directions=False, path_start=False, free_midpoints=False)
    ApPlusOptions(dynamic_via_speeds=False, free_rectification_points=False, free_midpoints=False)
    with pytest.raises(InvalidInputError, match="free_orientation = false has no effect unless max_deviation_m"):
        ApPlusOptions(free_orientation=False)  # false chooses a placement of improvement 3's points, not "off"
    ToppOptions(speed_margin=0.0, interpolant="pchip", bc_type="natural")  # the defaults


@pytest.mark.parametrize("args, needle", [
    (["--rows", "ap_b", "--planner-acceleration", "-5"],
     "--planner-acceleration (planner_acceleration_rad_s2): initial_acceleration_rad_s2 must be a value in "
     "[0.001, 10000], got -5"),
    (["--rows", "ila_a,toppra_ap_b", "--task", "experiments/tasks/ur5_four_points.toml"],
     "robot 'ur5' has no joint acceleration limits: the thesis planner's rows (ap_b) need --planner-acceleration")])
def test_reproduce_refuses_planner_settings_before_any_row(tmp_path, capsys, args, needle):
    """Both ran every row and wrote a complete table.csv with the thesis planner's rows as errors (exit 0 or 1)."""
    root = Path(__file__).resolve().parents[1]
    args = [a.replace("experiments/", f"{root}/experiments/") for a in args]
    assert main(["reproduce", "--out", str(tmp_path / "r"), "--quick", "--no-figures", *args]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and needle in err, err
    assert not (tmp_path / "r").exists()


def test_suite_and_reproduce_errors_name_the_file_they_come_from(tmp_path, capsys):
    """An entry's option refused while the suite's jobs are built, and a task's point outside another robot's limits,
    were one line that named no file."""
    root = Path(__file__).resolve().parents[1]
    suite = tmp_path / "v.toml"
    suite.write_text('name = "v"\n[[generators]]\nname = "irb6"\nrobot = "irb6"\nn_tasks = 1\nn_points = 3\n'
                     '[[methods]]\nkey = "a"\nmethod = "ap"\noptions = { variant = "lisitng" }\n')
    task = root / "experiments" / "tasks" / "ur5_four_points.toml"
    for args, needle in ((["suite", str(suite), "--out", str(tmp_path / "s")],
                          f"{suite}: unknown variant 'lisitng'; valid: listing, text"),
                         (["reproduce", "--out", str(tmp_path / "r"), "--quick", "--rows", "ila_a", "--task", str(task),
                           "--robot", "irb6"], f"{task}: P1: theta2 = -19.12 deg is outside [50.0, 130.0] deg")):
        assert main(args) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and needle in err, err
    assert not (tmp_path / "s").exists() and not (tmp_path / "r").exists()


@pytest.mark.parametrize("args", [["suite", "x.toml", "--workers", "abc"], ["reproduce", "--workers", "1.5"],
                                  ["plann"], ["plan"]])
def test_a_command_line_argparse_refuses_is_one_line_too(capsys, args):
    """argparse printed its usage before its error (four lines for --workers abc)."""
    with pytest.raises(SystemExit) as exc:
        main(args)
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("trajopt: error: trajopt") and "--help" in err, err


@pytest.mark.parametrize("method", ["ap_plus", "casadi"])
@pytest.mark.parametrize("env, needle", [
    ({"TRAJOPT_CASADI_STAGE_CODE": "garbage"}, "$TRAJOPT_CASADI_STAGE_CODE must be 'compiled' or 'vm', got 'garbage'"),
    ({"TRAJOPT_CASADI_OPT_LEVEL": "9"}, "$TRAJOPT_CASADI_OPT_LEVEL must be one of"),
    ({"TRAJOPT_CACHE_DIR": "{file}"}, "cache {file}/casadi cannot be made (Not a directory); set $TRAJOPT_CACHE_DIR"),
])
def test_a_bad_compiled_stage_setting_is_one_line_for_every_method_that_compiles(tmp_path, capsys, monkeypatch,
                                                                                  method, env, needle):
    """ap_plus's step 6 compiles its programme's functions as CasADi's T* does: a bad setting of the machine was
    recorded as every programme's failure and the plan returned ok without step 6 (1.2938 s instead of 1.1316 s)."""
    (tmp_path / "afile").write_text("")
    for name, value in env.items():
        monkeypatch.setenv(name, value.format(file=tmp_path / "afile"))
    task = tmp_path / "task.toml"
    task.write_text(_two(GOOD))
    assert main(["plan", str(task), "--out", str(tmp_path / "out"), "--method", method, "-o",
                 "stage_code=auto" if method == "casadi" else "epsilon=0.1"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and needle.format(file=tmp_path / "afile") in err, err


def test_a_compiler_that_fails_is_a_solver_failure_of_ap_plus_too(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("CC", "/bin/false")
    monkeypatch.setenv("TRAJOPT_CACHE_DIR", str(tmp_path / "empty_cache"))
    monkeypatch.delenv("TRAJOPT_CASADI_STAGE_CODE", raising=False)
    task = tmp_path / "task.toml"
    task.write_text(_two(GOOD))
    assert main(["plan", str(task), "--out", str(tmp_path / "out"), "--method", "ap_plus"]) == 1
    out = capsys.readouterr().out
    assert "ap_plus solver_failed: casadi: false failed to compile the stage function" in out, out
    assert "$TRAJOPT_CASADI_STAGE_CODE=vm" in out


@pytest.mark.parametrize("command", [["info"], ["plan", "{task}", "--method", "ila", "--out", "{out}"]])
def test_a_closed_or_full_standard_output_is_no_traceback(tmp_path, command):
    """`trajopt plan ... | head -1` ended in a BrokenPipeError traceback (exit 1), `> /dev/full` in an OSError one."""
    import subprocess
    import sys

    task = tmp_path / "task.toml"
    task.write_text(_two(GOOD))
    args = [sys.executable, "-m", "trajopt.cli", *(a.format(task=task, out=tmp_path / "out") for a in command)]
    # A pipe whose reader has already gone, as `head -1` leaves it: closing the reader before the command starts
    # makes its first write fail every time. (Reading one line and then closing raced: `info` could write all it
    # had into the pipe's buffer and exit 0 before the reader closed.)
    read_end, write_end = os.pipe()
    os.close(read_end)
    try:
        p = subprocess.run(args, stdout=write_end, stderr=subprocess.PIPE, text=True, timeout=120)
    finally:
        os.close(write_end)
    assert p.returncode == 141 and p.stderr == "", p.stderr  # 128 + SIGPIPE, quietly
    with open("/dev/full", "w") as full:
        q = subprocess.run(args, stdout=full, stderr=subprocess.PIPE, text=True, timeout=120)
    assert q.returncode == 2 and q.stderr == "trajopt: error: writing the standard output: No space left on device\n"


def test_a_monotone_rule_after_both_caps_is_refused():
    from trajopt.planner import PlannerOptions

    with pytest.raises(InvalidInputError, match="monotone_after_passes = 45 has no effect unless it is below a loop's"):
        PlannerOptions(monotone_after_passes=45, max_iterations_phase1=40, max_iterations_phase2=40)
    PlannerOptions(monotone_after_passes=45, max_iterations_phase1=40)  # phase 2's cap is 200: it acts there


def test_a_second_run_into_a_folder_in_use_is_refused_and_leaves_the_first_runs_files(tmp_path, capsys):
    """Two runs into one --out at once: the second's clean-up deleted the first's temporary files (a
    FileNotFoundError traceback at its rename) and the folder could end with one run's summary.json beside the
    other's trajectory.csv (campaign 5: 4 tracebacks and 1 mixed folder in 32 pairs of `plan`)."""
    import subprocess
    import sys

    out = tmp_path / "out"
    out.mkdir()
    (out / "summary.json").write_text("the running plan's\n")
    task = tmp_path / "task.toml"
    task.write_text(_two(GOOD))
    holder = subprocess.Popen([sys.executable, "-c", "import sys, time\nfrom trajopt.core.files import locked_out_dir\n"
                               "with locked_out_dir(sys.argv[1]):\n    print('held', flush=True)\n    time.sleep(120)",
                               str(out)], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout is not None and holder.stdout.readline() == "held\n"
        suite = Path(__file__).resolve().parents[1] / "experiments" / "suites" / "smoke.toml"
        for argv in (["plan", str(task), "--method", "ila"], ["reproduce", "--rows", "ila_a", "--no-figures"],
                     ["suite", str(suite), "--force"]):
            assert main([*argv, "--out", str(out)]) == 2
            assert capsys.readouterr().err == (f"trajopt: error: --out {out}: another trajopt run is writing into this "
                                               "folder; wait for it to end, or choose another folder\n"), argv
        assert [p.name for p in out.iterdir()] == ["summary.json"]
        assert (out / "summary.json").read_text() == "the running plan's\n"
    finally:
        holder.kill()  # SIGKILL: the lock ends with the process
        holder.wait()
    assert main(["plan", str(task), "--method", "ila", "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["summary.json", "trajectory.csv"]


def test_a_path_too_long_for_the_system_is_one_line(tmp_path, capsys):
    """A path component over 255 bytes: `Path.exists` raises ENAMETOOLONG (it answers False only for a missing
    path), a 22-26-line traceback in every command."""
    task = tmp_path / "task.toml"
    task.write_text(_two(GOOD))
    long = tmp_path / ("a" * 300)
    for argv, what in ((["plan", str(task), "--method", "ila", "--out", str(long)], "--out"),
                       (["plan", f"{long}.toml", "--out", str(tmp_path / "o")], "task file"),
                       (["reproduce", "--rows", "ila_a", "--out", str(long / "x")], "--out"),
                       (["suite-report", str(long)], "suite folder")):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert err.startswith(f"trajopt: error: {what} ") and err.endswith(
            "characters): File name too long; choose a shorter path\n") and err.count("\n") == 1, err


@pytest.mark.parametrize("move_rad", [1.3e-6, 1e-5, 1e-4])
def test_a_segment_below_the_thesis_planners_resolution_is_refused_by_ap_and_planned_by_the_others(move_rad):
    """Joint 1 moved by 1.3e-6 to 1e-4 rad (above the task's 1e-6 rad "identical point" threshold): the listing's
    STEP4/STEP5 take such a move for no move, the segment got no time, and `ap` ended in a ValueError (a NaN in step
    6's sampling; campaign 5). The other methods plan it."""
    from trajopt.bench.registry import solve
    from trajopt.core.tasks import Task, ViaPoint
    from trajopt.core.validation import validate

    robot = irb6()
    q0 = np.radians([0.0, 97.5, 234.7, 72.75, -90.0, 90.0])
    for command in ("MOVEA", "MOVEL"):
        task = Task(points=(ViaPoint(q_rad=tuple(q0)), ViaPoint(q_rad=tuple(q0 + np.r_[move_rad, 0, 0, 0, 0, 0]),
                                                                 command=command, name="P2")), name="tiny")
        with pytest.raises(InvalidInputError, match=re.escape(
                "P2: segment 1 moves no joint by more than the thesis planner's 0.00573 deg (0.0001 rad or m; the "
                f"most: joint 1 by {math.degrees(move_rad):.3g} deg), which its coordination (STEP5's EPS) takes for "
                "no move; remove one of the two points or move them apart")):
            solve("ap", robot, task)
    res = solve("toppra", robot, task)
    assert res.ok and validate(res.trajectory, robot, res.via_points_q, constraint_set=res.constraint_set).passed


def test_a_segment_just_above_the_thesis_planners_resolution_is_planned():
    from trajopt.bench.registry import solve
    from trajopt.core.tasks import Task, ViaPoint
    from trajopt.core.validation import validate

    robot = irb6()
    q0 = np.radians([0.0, 97.5, 234.7, 72.75, -90.0, 90.0])
    task = Task(points=(ViaPoint(q_rad=tuple(q0)), ViaPoint(q_rad=tuple(q0 + np.r_[1.3e-4, 0, 0, 0, 0, 0]))))
    res = solve("ap", robot, task)
    assert res.ok and 0 < res.duration_s < 0.01
    assert validate(res.trajectory, robot, res.via_points_q, constraint_set=res.constraint_set).passed


@pytest.fixture
def read_only_folder(tmp_path):
    """A folder nobody may write into: mode 555, or for root (whom modes do not stop) the immutable attribute."""
    import os
    import subprocess

    folder = tmp_path / "ro"
    folder.mkdir()

    def protect(on: bool) -> None:
        if os.geteuid() != 0:
            folder.chmod(0o555 if on else 0o755)
        elif subprocess.run(["chattr", "+i" if on else "-i", str(folder)], capture_output=True).returncode != 0:
            pytest.skip("root, and the file system has no immutable attribute (chattr)")

    yield folder, protect
    protect(False)


def test_a_folder_that_cannot_be_written_is_refused_before_the_work(tmp_path, capsys, read_only_folder):
    """A read-only --out: `plan` planned, then ended in an OSError traceback at its first write (exit 1), `suite`
    in sqlite3's "unable to open database file" (campaign 5)."""
    folder, protect = read_only_folder
    protect(True)
    task = tmp_path / "task.toml"
    task.write_text(_two(GOOD))
    suite = Path(__file__).resolve().parents[1] / "experiments" / "suites" / "smoke.toml"
    for argv, shown in ((["plan", str(task), "--method", "ila", "--out", str(folder)], f"{folder}: the folder"),
                        (["reproduce", "--rows", "ila_a", "--out", str(folder / "sub")], f"{folder / 'sub'}: {folder}"),
                        (["suite", str(suite), "--out", str(folder)], f"{folder}: the folder")):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert err == f"trajopt: error: --out {shown} is not writable; choose another output folder\n"


def test_a_suite_folder_that_cannot_be_written_is_read_as_it_is(tmp_path, capsys, read_only_folder, monkeypatch):
    """An intact store in a folder that cannot be written was "not a suite store ... or start over with --force":
    the wrong diagnosis, and advice that deletes every stored job (campaign 5). SQLite in WAL mode writes its journal
    beside the store even to read it; the store is now read as it is."""
    from trajopt.bench.suite import SuiteConfig, expand_jobs
    from trajopt.bench.suite.store import STORE_NAME, Store, load_jobs

    folder, protect = read_only_folder
    job = next(j for j in expand_jobs(SuiteConfig.from_toml(Path(__file__).resolve().parents[1] / "experiments"
                                                              / "suites" / "smoke.toml")) if j.entry == "ila")
    with Store(folder / STORE_NAME) as s:
        s.add(job, {"status": "ok", "duration_s": 1.5, "duration_feasible_s": 1.5, "compared_in": job.compared_in,
                    "compute_time_s": 0.1})
    protect(True)
    df = load_jobs(folder)
    assert list(df["job_key"]) == [job.key] and df["duration_s"].iloc[0] == 1.5
    assert main(["suite-report", str(folder), "--no-figures"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"trajopt: error: cannot write {folder / 'report.md'}: ") and err.count("\n") == 1, err
    with pytest.raises(InvalidInputError, match="the suite folder is not writable .* make it writable, or copy the "
                                                "folder elsewhere"):
        Store(folder / STORE_NAME)


def test_an_out_through_a_dangling_symbolic_link_is_refused_before_the_work(tmp_path, capsys):
    """`plan` planned, then said "cannot create the folder (File exists)": `exists()` is False for a dangling link,
    and mkdir cannot make the folder through it (campaign 5)."""
    task = tmp_path / "task.toml"
    task.write_text(_two(GOOD))
    link = tmp_path / "results"
    link.symlink_to(tmp_path / "gone" / "x")
    assert main(["plan", str(task), "--method", "ila", "--out", str(link / "run1")]) == 2
    assert capsys.readouterr().err == (f"trajopt: error: --out {link / 'run1'}: {link} is a symbolic link to "
                                       f"{tmp_path / 'gone' / 'x'}, which does not exist; create it, or choose another "
                                       "output folder\n")
