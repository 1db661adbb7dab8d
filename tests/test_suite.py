"""Suite engine, in process: config checks, seeded task generators, job keys, guarded execution, store, report."""

import math
import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from trajopt.bench.suite import GeneratorConfig, Store, SuiteConfig, expand_jobs, generate_tasks, generated_tasks
from trajopt.bench.suite import jobs as jobs_mod
from trajopt.bench.suite.config import MethodEntry
from trajopt.bench.suite.executor import run_guarded, shutdown
from trajopt.bench.suite.store import with_ratios
from trajopt.core.errors import InvalidInputError
from trajopt.core.robots import irb6

ROOT = Path(__file__).resolve().parents[1]
SMOKE = ROOT / "experiments" / "suites" / "smoke.toml"
SUITES = ROOT / "experiments" / "suites"


@pytest.fixture(scope="module")
def robot():
    return irb6()


@pytest.fixture(scope="module")
def smoke():
    return SuiteConfig.from_toml(SMOKE)


def test_default_suites_read_and_expand(smoke):
    for name in ("irb6", "ur5", "panda"):
        cfg = SuiteConfig.from_toml(SUITES / f"{name}.toml")
        assert sum(g.n_tasks for g in cfg.generators) >= 100
        assert {g.robot for g in cfg.generators} == {name}
        keys = {m.key for m in cfg.methods}
        assert {"ap_listing", "ap_text", "ila", "toppra_spline", "toppra_ap", "convex_topp_ap", "casadi_free",
                "casadi_dev_ap"} <= keys
        # T* is the best of six free-path solves (and of the bounded ones): from CasADi's own start, and from
        # ap_plus's trajectory with IPOPT's default and warm-start settings (all three with the uniform torque
        # margin), from CasADi's own start with local margins, from the local-margin optimum at ap_plus's deviation,
        # and from CasADi's own start refined (both sets)
        assert [m.key for m in cfg.methods if m.optimum] == ["casadi_free", "casadi_free_from_ap_plus",
                                                             "casadi_free_near_ap_plus", "casadi_free_local",
                                                             "casadi_free_from_dev_local", "casadi_free_refined"]
        refined = cfg.entry("casadi_free_refined")
        assert (refined.source, refined.constraint_sets, refined.options) == (
            None, None, {"n_nodes_per_phase": 10, "refine": True})
        # the optimum at ap_plus's deviation, refined likewise (issue 15's paired ratio), torque set
        bounded = cfg.entry("casadi_dev_ap_plus_refined")
        assert (bounded.source, bounded.use, bounded.optimum, bounded.options, bounded.constraint_sets) == (
            "ap_plus", "deviation_bound", False, {"n_nodes_per_phase": 10, "refine": True}, ("torque",))
        chained = next(m for m in cfg.methods if m.key == "casadi_free_from_dev_local")
        assert (chained.source, chained.use, chained.options["warm_first_solve"]) == (
            "casadi_dev_ap_plus_local", "warm_start", True)
        for key, near in (("casadi_free_from_ap_plus", False), ("casadi_free_near_ap_plus", True)):
            again = next(m for m in cfg.methods if m.key == key)
            assert (again.source, again.use, again.method) == ("ap_plus", "warm_start", "casadi")
            assert again.options.get("warm_first_solve", False) is near
        for key, source in (("casadi_free_local", None), ("casadi_dev_ap_plus_local", "ap_plus")):
            local = next(m for m in cfg.methods if m.key == key)
            assert (local.source, local.method) == (source, "casadi")
            assert local.options["torque_margin"] == 0.0 and local.options["local_margin_rounds"] > 0
    jobs = expand_jobs(smoke)
    assert len(jobs) == 3 * 6 and len({j.key for j in jobs}) == len(jobs)
    derived = [j for j in jobs if j.source is not None]
    assert {j.entry for j in derived} == {"toppra_ap", "casadi_dev_ap"}
    assert all(j.source.entry == "ap_listing" and j.source.task_id == j.task_id for j in derived)
    ila = [j for j in jobs if j.entry == "ila"]
    assert all(j.constraint_set == "speed+acceleration" and j.compared_in == "torque+speed" for j in ila)


@pytest.mark.parametrize("text, needle", [
    ('name = "x"\nbogus = 1\n[[methods]]\nkey = "a"\nmethod = "ap"\n', "unknown key bogus"),
    ('[[generators]]\nname = "g"\nn_points = "three"\n[[methods]]\nkey = "a"\nmethod = "ap"\n', "n_points"),
    ('[[generators]]\nname = "g"\n[[methods]]\nkey = "b"\nmethod = "toppra"\nsource = "a"\nuse = "retime"\n',
     "not an earlier entry"),
    ('[[generators]]\nname = "g"\n[[methods]]\nkey = "a"\nmethod = "ap"\nuse = "retime"\n', "source and use"),
    ('[[generators]]\nname = "g"\nspace = "polar"\n[[methods]]\nkey = "a"\nmethod = "ap"\n', "space"),
    ('[[generators]]\nname = "g"\n', "no [[methods]]"),
    ('constraint_sets = ["torque", "speed"]\n', "unknown set"),
    ('[[generators]]\nname = "g"\n[settings]\ntimeout_s = nan\n[[methods]]\nkey = "a"\nmethod = "ap"\n', "timeout_s"),
    ("[[generators]\n", "cannot read suite file"),
    ('[[generators]]\nname = "g"\nseed = -5\n[[methods]]\nkey = "a"\nmethod = "ap"\n', "seed must be >= 0"),
    ('[[generators]]\nname = "g"\nn_tasks = 100000000000\n[[methods]]\nkey = "a"\nmethod = "ap"\n',
     "n_tasks must be in [1, 10000]"),
    ('[[generators]]\nname = "g/h"\n[[methods]]\nkey = "a"\nmethod = "ap"\n', "a generator name must be"),
    ('[[generators]]\nname = "g"\n[[methods]]\nkey = ""\nmethod = "ap"\n', "a key must be letters"),
    ('[[generators]]\nname = "g"\n[[methods]]\nkey = "a/b"\nmethod = "ap"\n', "a key must be letters"),
    ('constraint_sets = []\n[[generators]]\nname = "g"\n[[methods]]\nkey = "a"\nmethod = "ap"\n',
     "constraint_sets is empty"),
    ('[[generators]]\nname = "g"\n[settings]\ntimeout_s = 0\n[[methods]]\nkey = "a"\nmethod = "ap"\n',
     "timeout_s must be > 0 s"),
    # 1e300 s and 1e18 MiB overflowed the executor (every job "crashed", exit 0); 1e15 draws ran for days
    ('[[generators]]\nname = "g"\n[settings]\ntimeout_s = 1e300\n[[methods]]\nkey = "a"\nmethod = "ap"\n',
     "settings.timeout_s must be <= 604800, got 1e+300"),
    ('[[generators]]\nname = "g"\n[settings]\nmemory_limit_mb = 1e18\n[[methods]]\nkey = "a"\nmethod = "ap"\n',
     "settings.memory_limit_mb must be <= 16777216, got 1e+18"),
    ('[[generators]]\nname = "g"\nmax_draws = 1e15\n[[methods]]\nkey = "a"\nmethod = "ap"\n',
     "max_draws must be <= 1000000, got 1e+15"),
    ('[[generators]]\nname = "g"\n[[methods]]\nkey = "a"\nmethod = "ap"\noptions = { epsilon = 0.3 }\n'
     'sweep = { epsilon = [0.5] }\n', "gives epsilon in both options and sweep; give it once"),
    ('[[generators]]\nname = "g"\n[[methods]]\nkey = 7\nmethod = "ap"\n',
     "methods[0].key must be a text (in quotes), got 7"),
    ('[[generators]]\nname = "g"\nseed = 1e30\n[[methods]]\nkey = "a"\nmethod = "ap"\n',
     "generators[0].seed must be an integer >= 0 (a numpy.random seed), got 1e+30"),
    ('description = { a = 1 }\n[[generators]]\nname = "g"\n[[methods]]\nkey = "a"\nmethod = "ap"\n',
     "description must be a text (in quotes)"),
])
def test_bad_suite_files_are_one_line_errors(tmp_path, text, needle):
    p = tmp_path / "bad.toml"
    p.write_text(text)
    with pytest.raises(InvalidInputError) as exc:
        SuiteConfig.from_toml(p)
    assert needle in str(exc.value) and "\n" not in str(exc.value)


def test_bad_options_are_refused_before_running(smoke):
    entry = replace(smoke.methods[0], options={"variant": "listing", "epsilon": 2.0})
    cfg = replace(smoke, methods=(entry, *smoke.methods[1:]))
    with pytest.raises(InvalidInputError, match=r"epsilon must be in \[0, 1\]"):
        expand_jobs(cfg)
    entry = replace(smoke.methods[0], options={"colour": "red"})
    with pytest.raises(InvalidInputError, match="has no option 'colour'"):
        expand_jobs(replace(smoke, methods=(entry, *smoke.methods[1:])))


def test_an_entry_whose_use_its_method_cannot_take_or_an_unknown_set_is_named_as_written(smoke):
    """Both named what the user did not write: the internal option (no option 'max_deviation_m') or no set at all."""
    ap = smoke.methods[0]
    ila = replace(ap, key="ila_bounded", method="ila", options={}, source=ap.key, use="deviation_bound")
    with pytest.raises(InvalidInputError, match="method entry 'ila_bounded': use = 'deviation_bound' needs a method "
                                                r"taking max_deviation_m \(ap_plus, casadi\), not 'ila'"):
        expand_jobs(replace(smoke, methods=(ap, ila)))
    cold = MethodEntry("casadi_cold", "casadi", options={"refine": False, "warm_first_solve": True},
                       constraint_sets=("torque",))
    with pytest.raises(InvalidInputError, match="method entry 'casadi_cold': warm_first_solve = true needs a warm "
                                                "start: give it a source and use = 'warm_start'"):
        expand_jobs(replace(smoke, methods=(ap, cold)))
    speedy = replace(ap, constraint_sets=("speedy",))
    with pytest.raises(InvalidInputError, match=r"unknown constraint set 'speedy'; valid sets: speed\+acceleration, "
                                                r"torque, torque\+speed"):
        expand_jobs(replace(smoke, methods=(speedy,)))


def test_a_refused_suite_leaves_no_folder_behind(tmp_path, smoke):
    from trajopt.bench.suite.runner import run_suite

    entry = replace(smoke.methods[0], options={"colour": "red"})
    with pytest.raises(InvalidInputError, match="has no option 'colour'"):
        run_suite(replace(smoke, methods=(entry, *smoke.methods[1:])), tmp_path / "new", progress=lambda *a, **k: None)
    assert not (tmp_path / "new").exists()


def test_a_deviation_bound_entry_is_checked_with_the_bound_its_source_gives(smoke):
    """``local_deviation_margins`` needs a bound, which a ``deviation_bound`` entry gets from its source at run time:
    the check before running accepts it there, and refuses it on an entry without a bound."""
    src = next(m for m in smoke.methods if m.method == "ap")
    local = {"refine": False, "local_margin_rounds": 2, "local_deviation_margins": True}
    bounded = MethodEntry("casadi_dev_local", "casadi", options=local, constraint_sets=("torque",),
                          source=src.key, use="deviation_bound")
    jobs = [j for j in expand_jobs(replace(smoke, methods=(*smoke.methods, bounded))) if j.entry == bounded.key]
    assert jobs and all(j.options["local_deviation_margins"] is True and "max_deviation_m" not in j.options
                        for j in jobs)
    free = MethodEntry("casadi_free_local_dev", "casadi", options=local, constraint_sets=("torque",))
    with pytest.raises(InvalidInputError, match="local_deviation_margins needs a deviation bound"):
        expand_jobs(replace(smoke, methods=(*smoke.methods, free)))


@pytest.mark.parametrize("space", ["joint", "cartesian"])
def test_generated_tasks_keep_their_bounds_and_are_seeded(robot, space):
    cfg = GeneratorConfig("g", n_tasks=6, n_points=(3, 6), space=space, movel_fraction=0.7, margin=0.1,
                          min_hand_distance_m=0.2, max_gravity_ratio=0.8)
    tasks = generate_tasks(robot, np.random.default_rng(5), cfg)
    again = generate_tasks(robot, np.random.default_rng(5), cfg)
    other = generate_tasks(robot, np.random.default_rng(6), cfg)
    assert [t.task for t in tasks] == [t.task for t in again]
    assert [t.task for t in tasks] != [t.task for t in other]
    lo, hi = robot.limits.q_lower_rad, robot.limits.q_upper_rad
    for gt in tasks:
        assert 3 <= len(gt.task.points) <= 6 and gt.task_id.startswith("g-")
        q = gt.task.joint_points(robot)
        if space == "joint":  # the drawn configurations, inside the limits with the margin
            assert np.all(q >= lo + 0.1 * (hi - lo)) and np.all(q <= hi - 0.1 * (hi - lo))
        else:  # IK may choose another solution: inside the limits
            assert np.all(q >= lo) and np.all(q <= hi)
        hand = robot.hand_positions(q)
        assert np.all(np.linalg.norm(np.diff(hand, axis=0), axis=1) >= 0.2 - 1e-9)
        gravity = np.abs(robot.gravity_torque_batch(q)) / robot.limits.tau_max_nm
        if space == "joint":
            assert gravity.max() <= 0.8
        # every MOVEL kept has a rectification point with an IK (both step-1 variants)
        from trajopt.planner.shape import step1_shape_constraints

        movel = np.array([c.value == "MOVEL" for c in gt.task.commands])
        for variant in ("listing", "text"):
            ok = step1_shape_constraints(robot, gt.task, q, variant=variant).rectifiable
            assert np.all(ok[movel])


@pytest.mark.parametrize("space", ["joint", "cartesian"])
def test_generated_obstacles_cross_a_segment_and_keep_the_via_points_out(robot, space):
    from trajopt.bench.suite.generators import OBSTACLE_POINT_CLEARANCE_M
    from trajopt.core.validation import segment_deviation_m

    cfg = GeneratorConfig("g", n_tasks=8, n_points=(3, 6), space=space, obstacles=2,
                          obstacle_radius_m=(0.05, 0.15))
    tasks = generate_tasks(robot, np.random.default_rng(5), cfg)
    assert [t.task for t in tasks] == [t.task for t in generate_tasks(robot, np.random.default_rng(5), cfg)]
    plain = generate_tasks(robot, np.random.default_rng(5), replace(cfg, obstacles=0))
    # the obstacles are drawn after a task's points: the first task's points are those of the plain generator
    assert tasks[0].task.points == plain[0].task.points and not plain[0].task.obstacles
    for gt in tasks:
        hand = robot.hand_positions(gt.task.joint_points(robot))
        assert [o.name for o in gt.task.obstacles] == ["O1", "O2"]
        for ob in gt.task.obstacles:
            assert 0.05 <= ob.radius_m <= 0.15
            assert ob.clearance_m(hand).min() >= OBSTACLE_POINT_CLEARANCE_M - 1e-9
            centre = np.asarray(ob.center_m)[None, :]
            lines = [float(segment_deviation_m(centre, a, b)[0]) for a, b in zip(hand[:-1], hand[1:], strict=True)]
            assert min(lines) < ob.radius_m  # the straight line of some segment passes through it
        gt.task.check_obstacles(robot)


def test_obstacle_keys_of_a_generator_are_checked(tmp_path):
    base = '[[generators]]\nname = "g"\n{}\n[[methods]]\nkey = "a"\nmethod = "ap"\n'
    p = tmp_path / "s.toml"
    p.write_text(base.format("obstacles = 2\nobstacle_radius_m = 0.1"))
    assert SuiteConfig.from_toml(p).generators[0].obstacle_radius_m == (0.1, 0.1)
    for line, needle in [("obstacles = -1", "obstacles must be >= 0"),
                         ("obstacles = 1.5", "obstacles must be a finite integer"),
                         ("obstacles = 1\nobstacle_radius_m = [0.2, 0.1]", "obstacle_radius_m[1] must be >= 0.2"),
                         ("obstacles = 1\nobstacle_radius_m = [0.0, 0.1]", "0 < min <= max"),
                         ("obstacles = 1\nobstacle_radius_m = 'big'", "must be a radius"),
                         ("obstacle_radius_m = [0.1, 0.2]", "obstacle_radius_m is given but obstacles is 0")]:
        p.write_text(base.format(line))
        with pytest.raises(InvalidInputError, match=re.escape(needle)):
            SuiteConfig.from_toml(p)
    cfg = GeneratorConfig("tight", n_tasks=1, n_points=(3, 3), obstacles=1, obstacle_radius_m=(5.0, 5.0),
                          max_draws=50)
    with pytest.raises(InvalidInputError, match="lower obstacle_radius_m"):
        generate_tasks(irb6(), np.random.default_rng(0), cfg)


def test_generator_gives_up_with_a_clear_error(robot):
    cfg = GeneratorConfig("tight", n_tasks=1, n_points=(3, 3), min_hand_distance_m=50.0, max_draws=20)
    with pytest.raises(InvalidInputError, match="min_hand_distance_m"):
        generate_tasks(robot, np.random.default_rng(0), cfg)
    with pytest.raises(InvalidInputError, match="max_gravity_ratio"):
        generate_tasks(robot, np.random.default_rng(0), replace(cfg, max_gravity_ratio=1e-6, min_hand_distance_m=0))


def test_job_keys_hash_every_input_and_the_version(smoke, monkeypatch):
    jobs = expand_jobs(smoke)
    assert [j.key for j in expand_jobs(smoke)] == [j.key for j in jobs]  # reproducible
    j = jobs[0]
    base = dict(robot=j.robot, task=j.task, method=j.method, options=j.options, constraint_set=j.constraint_set,
                source_key=None, use=None)
    assert jobs_mod.job_key(**base) == j.key
    assert jobs_mod.job_key(**(base | {"options": j.options | {"epsilon": 0.2}})) != j.key
    moved = {**j.task, "points": [dict(p) for p in j.task["points"]]}
    moved["points"][0]["q_rad"] = [moved["points"][0]["q_rad"][0] + 1e-12, *moved["points"][0]["q_rad"][1:]]
    assert jobs_mod.job_key(**(base | {"task": moved})) != j.key
    assert jobs_mod.job_key(**(base | {"constraint_set": "torque+speed"})) != j.key
    monkeypatch.setattr(jobs_mod, "package_version", lambda: "99.0")
    assert jobs_mod.job_key(**base) != j.key


@pytest.mark.parametrize("name", ["irb6", "ur5", "panda"])
def test_the_committed_suites_keys_are_generated_again_on_this_machine(name):
    # the Cartesian tasks generated here give the keys of the committed rows, so a re-run imports them instead of
    # planning them again: a key hashes its task's numbers to the last bit. With numpy's arctan2 in these tasks'
    # roll-pitch-yaw, 10 / 9 / 11 of the first 12 IRB-6 / UR5 / Panda Cartesian tasks got other keys on a CPU with
    # AVX-512 (numpy's SIMD loop differs there in the last bit; twenty-third session). The first 12 tasks of each
    # Cartesian generator (the same seed, so the same tasks) and one entry keep the test short.
    cfg = SuiteConfig.from_toml(SUITES / f"{name}.toml")
    cart = [replace(g, n_tasks=12) for g in cfg.generators if g.space == "cartesian"]
    assert len(cart) == 1
    jobs = expand_jobs(replace(cfg, generators=tuple(cart), methods=(cfg.entry("ap_listing"),)), check_options=False)
    rows = pd.read_csv(SUITES / name / "jobs.csv", usecols=["job_key", "method"])
    stored = set(rows.loc[rows["method"] == "ap_listing", "job_key"])
    missing = [j.task_id for j in jobs if j.key not in stored]
    assert len(jobs) == 12 and not missing, f"{len(missing)} of 12 tasks have other keys: {missing}"


def test_a_derived_job_runs_its_source_and_measures_in_its_comparison_set(smoke):
    jobs = {(j.task_id, j.entry): j for j in expand_jobs(smoke)}
    tid = sorted({t for t, _ in jobs})[0]
    ap = jobs_mod.run_job(jobs[tid, "ap_listing"].to_dict())
    topp = jobs_mod.run_job(jobs[tid, "toppra_ap"].to_dict())
    assert ap["status"] == "ok" and topp["status"] == "ok"
    # TOPP-RA re-times AP's path: same geometric path (same deviation), not slower than AP's feasible time
    np.testing.assert_allclose(topp["max_deviation_cm"], ap["max_deviation_cm"], rtol=1e-3)
    assert topp["duration_feasible_s"] <= ap["duration_feasible_s"]
    ila = jobs_mod.run_job(jobs[tid, "ila"].to_dict())
    assert ila["status"] == "ok" and ila["compared_in"] == "torque+speed"


def test_guarded_execution_turns_timeouts_and_crashes_into_rows(smoke):
    job = next(j for j in expand_jobs(smoke) if j.entry == "casadi_free")
    try:
        row = run_guarded(job.to_dict(), timeout_s=0.05, memory_limit_mb=4000)
        assert row["status"] == "timeout" and "0.05 s" in row["message"]
        row = run_guarded(job.to_dict(), timeout_s=60, memory_limit_mb=120)  # too little to import numpy
        assert row["status"] == "crashed" and "memory" in row["message"]
        row = run_guarded(job.to_dict(), timeout_s=120, memory_limit_mb=4000)  # a fresh child after both
        assert row["status"] == "ok" and row["duration_s"] > 0
    finally:
        shutdown()


def test_store_keeps_each_job_once_and_joins_t_star(tmp_path, smoke):
    jobs = [j for j in expand_jobs(smoke) if j.task_id == "irb6-0000"]
    rows = {"casadi_free": 1.0, "toppra_spline": 1.25, "ap_listing": 1.5, "ila": 2.0}
    with Store(tmp_path / "s.sqlite") as s:
        for j in jobs:
            if j.entry in rows:
                r = {"status": "ok", "duration_s": rows[j.entry], "duration_feasible_s": rows[j.entry],
                     "compared_in": j.compared_in, "compute_time_s": 0.1}
                assert s.add(j, r)
                assert not s.add(j, r)  # the primary key: at most once
        assert s.count() == 4
        frame = s.frame()
        df = frame.set_index("method")
    assert df.loc["toppra_spline", "t_star_s"] == 1.0 and df.loc["toppra_spline", "ratio_to_optimum"] == 1.25
    assert df.loc["ap_listing", "ratio_to_optimum"] == 1.5
    assert math.isnan(df.loc["ila", "ratio_to_optimum"])  # no T* in torque+speed in this store
    assert list(frame.columns[:13]) == ["job_key", "robot", "task", "method", "constraint_set", "status",
                                                   "duration_s", "duration_feasible_s", "t_star_s",
                                                   "ratio_to_optimum", "max_deviation_cm", "compute_time_s",
                                                   "message"]


def test_ratios_use_the_optimum_of_the_same_task_and_set():
    df = pd.DataFrame({"job_key": list("abcde"), "robot": "r", "task": ["t1", "t1", "t2", "t2", "t1"],
                       "method": ["opt", "m", "opt", "m", "m2"], "constraint_set": "torque",
                       "compared_in": ["torque", "torque", "torque", "torque", "torque+speed"],
                       "status": "ok", "duration_s": [1.0, 2.0, 4.0, 5.0, 3.0],
                       "duration_feasible_s": [1.0, 2.0, 4.0, 5.0, 3.0], "optimum": [1, 0, 1, 0, 0],
                       "max_deviation_cm": 0.0, "compute_time_s": 0.0, "message": ""})
    r = with_ratios(df).set_index("job_key")["ratio_to_optimum"]
    assert r["b"] == 2.0 and r["d"] == 1.25 and math.isnan(r["e"])


def test_a_refused_job_has_no_ratio_and_an_ap_row_below_t_star_is_a_best_known_motion():
    """A validation_failed AP plan had ratio 575.9 (a 159 x scaling of a refused trajectory); an ok AP row that passes
    as it is, shorter than T*, went unreported by the best-known-motion section (only casadi and ap_plus counted)."""
    from trajopt.bench.suite.report import best_known_table

    rows = [("casadi_free", "casadi", 1, "ok", "pass", 2.0), ("ap_listing", "ap", 0, "ok", "pass", 1.94),
            ("ap_text", "ap", 0, "validation_failed", "fail", 644.2), ("ila", "ila", 0, "ok", "pass", 1.5)]
    df = pd.DataFrame([{"job_key": m, "robot": "r", "task": "t", "method": m, "method_name": name, "optimum": opt,
                        "constraint_set": "torque", "compared_in": "torque", "status": st, "verdict": v,
                        "duration_s": d, "duration_feasible_s": d, "max_deviation_cm": 0.0, "compute_time_s": 0.0,
                        "message": ""} for m, name, opt, st, v, d in rows])
    out = with_ratios(df).set_index("job_key")
    assert math.isnan(out.loc["ap_text", "ratio_to_optimum"]) and out.loc["ap_text", "duration_feasible_s"] == 644.2
    assert out.loc["ap_listing", "ratio_to_optimum"] == 1.94 / 2.0
    best = best_known_table(out.reset_index()).iloc[0]
    assert best["t_star_above_best"] == 1 and best["best_held_by"] == "ap_listing 1"  # not ILA, which passes near
    assert best["t_star_over_best_median"] == pytest.approx(2.0 / 1.94, rel=1e-12)


def test_t_star_counts_every_ok_casadi_motion_and_names_its_entry():
    """A bounded CasADi optimum shorter than the free-path solve is T* (a motion of the free-path problem too), an
    equal one is not named; an ap_plus row, a CasADi row that is not ok and one without a feasible duration are not
    candidates."""
    rows = [("a", "casadi_free", "casadi", 1, "ok", 2.0), ("a", "casadi_dev", "casadi", 0, "ok", 1.6),
            ("a", "ap_plus", "ap_plus", 0, "ok", 1.5), ("a", "casadi_x", "casadi", 0, "not_converged", 0.5),
            ("a", "casadi_y", "casadi", 0, "ok", float("nan")),
            ("b", "casadi_free", "casadi", 1, "ok", 3.0), ("b", "casadi_dev", "casadi", 0, "ok", 3.3),
            ("b", "ap_plus", "ap_plus", 0, "ok", 3.6),
            ("c", "casadi_dev", "casadi", 0, "ok", 2.5), ("c", "casadi_free", "casadi", 1, "ok", 2.5)]
    df = pd.DataFrame([{"job_key": f"{t}-{m}", "robot": "r", "task": t, "method": m, "method_name": name,
                        "optimum": opt, "constraint_set": "torque", "compared_in": "torque", "status": st,
                        "duration_s": d, "duration_feasible_s": d, "max_deviation_cm": 0.0, "compute_time_s": 0.0,
                        "message": ""} for t, m, name, opt, st, d in rows])
    out = with_ratios(df).set_index("job_key")
    assert out.loc["a-ap_plus", "t_star_s"] == 1.6 and out.loc["a-ap_plus", "t_star_method"] == "casadi_dev"
    assert out.loc["a-ap_plus", "ratio_to_optimum"] == 1.5 / 1.6
    assert out.loc["b-ap_plus", "t_star_s"] == 3.0 and out.loc["b-ap_plus", "t_star_method"] == "casadi_free"
    assert out.loc["b-casadi_dev", "ratio_to_optimum"] == 3.3 / 3.0
    assert out.loc["c-casadi_dev", "t_star_method"] == "casadi_free"  # equal: the free-path solve holds T*
    assert with_ratios(out.reset_index()).equals(out.reset_index())  # joined again: the same frame

    from trajopt.bench.suite.report import t_star_table
    table = t_star_table(out.reset_index())
    assert table.iloc[0][["tasks", "bounded", "held_by"]].tolist() == [3, 1, "casadi_dev 1, casadi_free 2"]


def test_generated_tasks_of_a_suite_are_reproducible(smoke):
    a, b = generated_tasks(smoke), generated_tasks(smoke)
    assert [t.task for t in a] == [t.task for t in b] and len(a) == 3


def test_trajectories_are_stored_on_request_only(tmp_path, smoke, robot):
    job = next(j for j in expand_jobs(smoke) if j.entry == "toppra_spline" and j.task_id == "irb6-0000")
    plain = jobs_mod.run_job(job.to_dict())
    kept = jobs_mod.run_job(job.to_dict(), store_trajectory=True)
    assert "trajectory" not in plain and isinstance(kept["trajectory"], bytes)
    with Store(tmp_path / "s.sqlite") as s:
        s.add(job, kept)
        traj = s.trajectory(job.key)
    assert traj.duration_s == kept["duration_s"]  # exact: the pieces are stored as they are
    via_q = np.array([p["q_rad"] for p in job.task["points"]])
    np.testing.assert_allclose(traj.q(traj.via_times_s), via_q, atol=1e-9)  # the validator's via tolerance


def test_bad_folders_and_counts_are_one_line_errors(tmp_path, capsys):
    """A file or a damaged store where a suite folder belongs, too many local workers, and an empty --rows list
    each give exit 2 and one line (before, a sqlite3 traceback, 100,000 worker processes, and every row)."""
    from trajopt.cli import main

    note = tmp_path / "note.toml"
    note.write_text("x = 1\n")
    damaged = tmp_path / "damaged"
    damaged.mkdir()
    (damaged / "store.sqlite").write_text("not a database\n")
    cases = [(["suite-report", str(note)], "is a file; give the suite folder"),
             (["suite-report", str(damaged)], "store.sqlite is not a suite store (file is not a database)"),
             (["suite", str(SMOKE), "--out", str(damaged)], "is not a suite store"),
             (["suite", str(SMOKE), "--out", str(tmp_path / "w"), "--workers", "100000"], "--workers must be in [1, "),
             (["reproduce", "--rows", ",", "--out", str(tmp_path / "r")], "--rows ',' names no row")]
    for args, needle in cases:
        assert main(args) == 2, args
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and needle in err, (args, err)
    # an empty file given as the store is read, not made into a new store
    from trajopt.bench.suite.store import load_jobs

    (tmp_path / "zero.sqlite").write_bytes(b"")
    with pytest.raises(InvalidInputError, match="zero.sqlite is empty: not a suite store"):
        load_jobs(tmp_path / "zero.sqlite")
    assert (tmp_path / "zero.sqlite").stat().st_size == 0
    assert not (tmp_path / "w").exists() and not (tmp_path / "r").exists()
    assert (damaged / "store.sqlite").read_text() == "not a database\n"  # refused, not overwritten


@pytest.mark.parametrize("content, needle", [(b"{bad", "is not JSON (Expecting property name"),
                                             (b"[1, 2]", "is a JSON list, not an object"),
                                             (b"\xff\xfe", "is not JSON ('utf-8' codec can't decode")])
def test_a_damaged_suite_json_is_one_line(tmp_path, capsys, content, needle):
    """``suite-report`` on a folder whose suite.json is damaged: exit 2 and one line naming the file (a
    JSONDecodeError, UnicodeDecodeError or AttributeError traceback before)."""
    from trajopt.cli import main

    folder = tmp_path / "irb6"
    folder.mkdir()
    (folder / "jobs.csv").write_bytes((SUITES / "irb6" / "jobs.csv").read_bytes())
    (folder / "suite.json").write_bytes(content)
    assert main(["suite-report", str(folder), "--no-figures"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f"{folder / 'suite.json'} {needle}" in err, err
    (folder / "suite.json").unlink()  # without it the report is written
    assert main(["suite-report", str(folder), "--no-figures"]) == 0 and (folder / "report.md").exists()


@pytest.mark.parametrize("kind", ["folder", "not utf-8"])
def test_a_damaged_report_md_of_a_clone_is_one_line(tmp_path, capsys, kind):
    """A clone's folder keeps its run lines in report.md; a folder or a non-UTF-8 file there: exit 2 and one line
    naming it, for ``suite-report`` and for a resumed ``suite`` (an IsADirectoryError or UnicodeDecodeError
    traceback before)."""
    from trajopt.cli import main

    folder = tmp_path / "irb6"
    folder.mkdir()
    (folder / "jobs.csv").write_bytes((SUITES / "irb6" / "jobs.csv").read_bytes())
    report = folder / "report.md"
    if kind == "folder":
        report.mkdir()
    else:
        report.write_bytes(b"\xff\xfe - run: x")
    needle = f"{report} is {'a folder' if kind == 'folder' else 'unreadable'}"
    for args in (["suite-report", str(folder), "--no-figures"], ["suite", str(SUITES / "irb6.toml"), "--out",
                                                                  str(folder)]):
        assert main(args) == 2, args
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and needle in err, (args, err)
    assert not (folder / "store.sqlite").exists()  # refused before a store is made: the next run imports the CSV


def test_any_value_anywhere_in_a_suite_file_is_read_or_refused_with_the_package_error():
    """Fuzzing the smoke suite: each key and each array entry replaced by an odd value, or removed; the suite is
    read and expanded into jobs, or InvalidInputError says why (foreign exceptions found by this: ``generators = 0``
    and ``methods = 0`` (TypeError), ``source = [1, 2]`` (TypeError), ``n_points = 1e30`` (numpy's ValueError))."""
    import copy
    import tomllib

    base = tomllib.loads((ROOT / "experiments" / "suites" / "smoke.toml").read_text())
    odd = ["0", "-1", "", "abc", "nan", 0, -1, 1.5, math.nan, math.inf, True, [1, 2], [], {}, {"a": 1}, 10**30,
           "x" * 300, [None], ["torque", 5], [[1]], "torque", None]

    def paths(node, prefix=()):
        items = node.items() if isinstance(node, dict) else enumerate(node) if isinstance(node, list) else ()
        for k, v in items:
            yield prefix + (k,)
            yield from paths(v, prefix + (k,))

    tasks_of = {}
    for path in list(paths(base)):
        for value in odd:
            data = copy.deepcopy(base)
            parent = data
            for k in path[:-1]:
                parent = parent[k]
            if value is None:
                parent.pop(path[-1])
            else:
                parent[path[-1]] = value
            try:
                config = SuiteConfig.from_dict(data, where="fuzz")
                key = repr(config.generators)
                if key not in tasks_of:
                    tasks_of[key] = generated_tasks(config)
                expand_jobs(config, tasks_of[key])
            except InvalidInputError as exc:
                assert "\n" not in str(exc), (path, value)


def test_casadi_rows_carry_their_resolution(tmp_path, smoke):
    """A CasADi row holds the nodes per phase of its reported solve and, refined, the gap of its last two levels;
    the store keeps them, the export writes them, the report tabulates them, and older stores and exports (without
    the columns) still read."""
    from trajopt.bench.suite.report import resolution_table
    from trajopt.bench.suite.store import RESOLUTION_COLUMNS, export, load_jobs, read_csv_rows

    jobs = [j for j in expand_jobs(smoke) if j.task_id == "irb6-0000"]
    job = next(j for j in jobs if j.entry == "casadi_free")
    single = jobs_mod._run(job)
    assert single.row["status"] == "ok"
    assert single.row["nodes_per_phase"] == 6 and single.row["resolution_gap"] is None  # one solve: no gap
    refined_job = replace(job, key=job.key + "r", options={**job.options, "refine": True, "max_nodes_per_phase": 12})
    refined = jobs_mod._run(refined_job)
    history = refined.result.diagnostics.refinement  # (N, T* [s], iterations, solve time [s]) per level
    assert [h[0] for h in history] == [6, 12] and refined.row["nodes_per_phase"] == 12
    assert refined.row["resolution_gap"] == (history[0][1] - history[1][1]) / history[1][1]
    ap = jobs_mod._run(next(j for j in jobs if j.entry == "ap_listing"))
    assert not set(RESOLUTION_COLUMNS) & set(ap.row)  # a method without a transcription has neither
    with Store(tmp_path / "store.sqlite") as s:
        for j, m in ((job, single), (refined_job, refined)):
            assert s.add(j, m.row)
        export(s, tmp_path)
    df = load_jobs(tmp_path).set_index("job_key")
    assert df.loc[refined_job.key, "nodes_per_phase"] == 12
    assert df.loc[refined_job.key, "resolution_gap"] == refined.row["resolution_gap"]
    assert math.isnan(df.loc[job.key, "resolution_gap"])
    csv = read_csv_rows(tmp_path / "jobs.csv").set_index("job_key")
    assert csv.loc[refined_job.key, "resolution_gap"] == pytest.approx(refined.row["resolution_gap"], rel=1e-15)
    table = resolution_table(df.reset_index()).iloc[0]
    assert (table["nodes_per_phase"], table["single_solves"], table["refined"]) == ("6, 12", 1, 1)
    assert table["gap_median"] == pytest.approx(refined.row["resolution_gap"], rel=1e-15)
    # an export made before the columns reads, with them empty
    old = pd.read_csv(tmp_path / "jobs.csv").drop(columns=RESOLUTION_COLUMNS)
    old.to_csv(tmp_path / "old.csv", index=False)
    old_rows = read_csv_rows(tmp_path / "old.csv")
    assert old_rows["nodes_per_phase"].isna().all()
    # the report lists an old export's CasADi rows as unrecorded, and a folder resumed from one (old rows beside new
    # ones of another entry) lists every CasADi entry, not only the new one
    (unrec,) = resolution_table(old_rows).to_dict("records")
    assert (unrec["method"], unrec["ok"], unrec["nodes_per_phase"], unrec["unrecorded"]) == ("casadi_free", 2, "-", 2)
    mixed = pd.concat([old_rows, df.reset_index().assign(method="casadi_new")], ignore_index=True)
    by_method = resolution_table(mixed).set_index("method")
    assert by_method.loc["casadi_free", "unrecorded"] == 2 and by_method.loc["casadi_new", "unrecorded"] == 0
    assert by_method.loc["casadi_new", "nodes_per_phase"] == "6, 12"
    # a store made before the columns gains them; its rows have them empty, new rows fill them
    import sqlite3

    from trajopt.bench.suite import store as store_mod

    fields = [f for f in store_mod._FIELDS if f not in RESOLUTION_COLUMNS]
    db = sqlite3.connect(tmp_path / "old.sqlite")
    kinds = {f: "TEXT PRIMARY KEY" if f == "job_key" else "REAL" if f in store_mod._REAL else
             "INTEGER" if f in store_mod._INT else "TEXT" for f in fields}
    db.execute("CREATE TABLE jobs (" + ", ".join(f"{f} {k}" for f, k in kinds.items()) + ", trajectory BLOB)")
    db.execute("INSERT INTO jobs (job_key, task, method, status, optimum) VALUES ('k', 't', 'm', 'ok', 0)")
    db.commit()
    db.close()
    with Store(tmp_path / "old.sqlite") as s:
        assert s.add(refined_job, refined.row)
        frame = s.frame().set_index("job_key")
    assert frame.loc[refined_job.key, "nodes_per_phase"] == 12 and pd.isna(frame.loc["k", "nodes_per_phase"])


def test_the_best_known_motion_counts_only_rows_through_the_via_points_within_the_limits():
    """T* over the best known motion: a bounded CasADi row or an ap_plus row shorter than T* counts (and is named);
    an ILA row (it may cut the via points), a CasADi row failing the validator and one not ok do not; a task whose
    T* is the shortest has the factor 1."""
    from trajopt.bench.suite.report import best_known_table

    def row(task, method, name, t, t_star, verdict="pass", status="ok", cs="torque"):
        return {"robot": "ur5", "compared_in": cs, "task": task, "method": method, "method_name": name,
                "duration_feasible_s": t, "t_star_s": t_star, "verdict": verdict, "status": status}

    df = pd.DataFrame([row("a", "casadi_free", "casadi", 1.0, 1.0), row("a", "casadi_dev", "casadi", 0.9, 1.0),
                       row("a", "ila", "ila", 0.5, 1.0), row("a", "casadi_x", "casadi", 0.4, 1.0, verdict="fail"),
                       row("b", "casadi_free", "casadi", 2.0, 2.0), row("b", "ap_plus", "ap_plus", 1.6, 2.0),
                       row("b", "casadi_y", "casadi", 0.1, 2.0, status="not_converged"),
                       row("c", "casadi_free", "casadi", 3.0, 3.0), row("c", "ap_plus", "ap_plus", 3.3, 3.0),
                       row("d", "casadi_speed", "casadi", 1.0, float("nan"), cs="torque+speed")])
    table = best_known_table(df)
    assert len(table) == 1  # the torque+speed task has no T*: no row
    r = table.iloc[0]
    assert (r["tasks"], r["t_star_above_best"], r["best_held_by"]) == (3, 2, "ap_plus 1, casadi_dev 1")
    assert r["t_star_over_best_max"] == pytest.approx(1.25, rel=1e-15)  # task b: 2.0 / 1.6
    assert r["t_star_over_best_median"] == pytest.approx(1.0 / 0.9, rel=1e-15)  # factors 1/0.9, 1.25, 1


@pytest.mark.parametrize("column, value", [("duration_s", "abc"), ("compute_time_s", "1,5"), ("n_points", "three"),
                                           ("resolution_gap", "n/a"), ("nodes_per_phase", "10x")])
def test_a_damaged_export_is_refused_by_line_and_column(tmp_path, capsys, smoke, column, value):
    """A text where a number belongs in a clone's jobs.csv: one error naming the line and the column, both when the
    folder is read and when a run imports it into a store (a ValueError traceback before)."""
    from trajopt.bench.suite.store import export, import_csv, load_jobs

    jobs = [j for j in expand_jobs(smoke) if j.task_id == "irb6-0000"][:3]
    with Store(tmp_path / "store.sqlite") as s:
        for j in jobs:
            s.add(j, {"status": "ok", "duration_s": 1.0, "duration_feasible_s": 1.0, "compute_time_s": 0.1,
                      "nodes_per_phase": 6})
        export(s, tmp_path)
    clone = tmp_path / "clone"
    clone.mkdir()
    df = pd.read_csv(tmp_path / "jobs.csv", dtype=str, keep_default_na=False)
    df.loc[1, column] = value
    df.to_csv(clone / "jobs.csv", index=False)
    message = f"line 3, column {column}: {value!r} is not a number"
    with pytest.raises(InvalidInputError, match=re.escape(message)):
        load_jobs(clone)
    with Store(tmp_path / "new.sqlite") as s, pytest.raises(InvalidInputError, match=re.escape(message)):
        import_csv(s, clone / "jobs.csv", {j.key: j for j in jobs})
    from trajopt.cli import main

    assert main(["suite", str(SMOKE), "--out", str(clone)]) == 2  # a resumed run: refused before a store is made
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and message in err, err
    assert not (clone / "store.sqlite").exists()
    df.loc[1, column] = pd.read_csv(tmp_path / "jobs.csv", dtype=str, keep_default_na=False).loc[1, column]
    df.to_csv(clone / "jobs.csv", index=False)
    assert len(load_jobs(clone)) == 3  # the same file, mended, reads


def test_the_resolution_suite_holds_the_suites_first_tasks():
    """``resolution.toml`` claims the first 8 tasks of each generator of the three suites: its generators are the
    suites' own but for the number of tasks, and a generator's tasks are a prefix of a longer run of it (they are
    drawn in turn from one random source)."""
    from trajopt.bench.suite.generators import task_to_dict

    res = {g.name: g for g in SuiteConfig.from_toml(SUITES / "resolution.toml").generators}
    suites = {g.name: g for name in ("irb6", "ur5", "panda")
              for g in SuiteConfig.from_toml(SUITES / f"{name}.toml").generators}
    assert res.keys() == suites.keys()
    for name, gen in res.items():
        assert gen.n_tasks == 8 <= suites[name].n_tasks and replace(gen, n_tasks=suites[name].n_tasks) == suites[name]
    full = SuiteConfig.from_toml(SUITES / "irb6.toml")
    short, long = (generated_tasks(replace(full, generators=(replace(res["irb6-cart"], n_tasks=n),))) for n in (2, 4))
    assert [task_to_dict(t.task) for t in short] == [task_to_dict(t.task) for t in long[:2]]


def test_the_pairing_at_the_same_deviation_divides_by_each_bounded_entry_and_by_the_best_of_them():
    """Each bounded entry is paired with its own source job; with two bounded entries of one source, a further row
    divides by the shorter ok one per task (a task with one ok counts; a failed source counts nowhere)."""
    from trajopt.bench.suite.report import same_deviation_table

    def row(key, task, method, t, status="ok", source=None):
        return {"job_key": key, "robot": "ur5", "task": task, "method": method, "status": status,
                "duration_feasible_s": t, "max_deviation_cm": 2.0, "source_key": source,
                "source_use": "deviation_bound" if source else None}

    df = pd.DataFrame([row("s1", "a", "ap_plus", 1.2), row("s2", "b", "ap_plus", 2.2), row("s3", "c", "ap_plus", 3.0),
                       row("s4", "d", "ap_plus", float("nan"), status="solver_failed"),
                       row("u1", "a", "dev", 1.0, source="s1"), row("u2", "b", "dev", 2.0, source="s2"),
                       row("u3", "c", "dev", 1.0, status="not_converged", source="s3"),
                       row("u4", "d", "dev", 1.0, source="s4"),
                       row("v1", "a", "dev_local", 1.1, source="s1"), row("v2", "b", "dev_local", 1.6, source="s2"),
                       row("v3", "c", "dev_local", 2.5, source="s3"),
                       row("v4", "d", "dev_local", 1.0, source="s4")])
    table = same_deviation_table(df).set_index("bounded_optimum")
    assert list(table.index) == ["dev", "dev_local", "best of dev, dev_local"]
    assert table.loc["dev", "pairs"] == 2 and table.loc["dev", "ratio_max"] == pytest.approx(1.2, rel=1e-15)
    assert table.loc["dev_local", "pairs"] == 3
    best = table.loc["best of dev, dev_local"]
    assert best["pairs"] == 3 and best["source"] == "ap_plus"  # a: 1.2 / 1.0, b: 2.2 / 1.6, c: 3.0 / 2.5
    assert best["ratio_median"] == pytest.approx(1.2, rel=1e-15)
    assert best["ratio_max"] == pytest.approx(2.2 / 1.6, rel=1e-15)


@pytest.mark.parametrize("damage, needle", [
    ("truncated", "the file ends inside a row (truncated?)"),
    ("status", "line 3, column status: 'banana' is not a status"),
    ("empty", "the file is empty, not a suite export"), ("binary", "not a suite export (UnicodeDecodeError)"),
    ("repeated", "lines 2 and 5 hold the same job")])
def test_a_truncated_or_edited_export_is_refused_not_imported_as_complete(tmp_path, smoke, damage, needle):
    """A jobs.csv cut inside its last row was imported with that row's empty cells as an ok job (never run again);
    an edited status or a repeated row was imported; an empty or binary file was a pandas or codec traceback."""
    from trajopt.bench.suite.store import export, load_jobs

    jobs = [j for j in expand_jobs(smoke) if j.task_id == "irb6-0000"][:3]
    with Store(tmp_path / "store.sqlite") as s:
        for j in jobs:
            s.add(j, {"status": "ok", "duration_s": 1.0, "duration_feasible_s": 1.0, "compute_time_s": 0.1})
        export(s, tmp_path)
    clone = tmp_path / "clone"
    clone.mkdir()
    raw = (tmp_path / "jobs.csv").read_bytes()
    damaged = {"truncated": raw[:-40], "status": raw.replace(b",ok,", b",banana,", 2).replace(b",banana,", b",ok,", 1),
               "empty": b"", "binary": b"\xff\xfe\x00garbage\n",
               # a row repeated (campaign 5: an edited copy first was imported, and the report counted both)
               "repeated": raw + raw.splitlines(keepends=True)[1]}[damage]
    (clone / "jobs.csv").write_bytes(damaged)
    with pytest.raises(InvalidInputError, match=re.escape(needle)):
        load_jobs(clone)


def test_another_programs_sqlite_file_and_an_empty_store_are_one_line_errors(tmp_path, capsys):
    import sqlite3

    from trajopt.cli import main

    other = tmp_path / "other"
    other.mkdir()
    with sqlite3.connect(other / "store.sqlite") as db:
        db.execute("CREATE TABLE jobs (id INTEGER, name TEXT)")
    empty = tmp_path / "empty"
    Store(empty / "store.sqlite").close()
    for args, needle in ((["suite-report", str(other)], "is not a suite store (its jobs table has no column job_key"),
                         (["suite-report", str(empty)], "no job is stored yet (an interrupted or refused run)")):
        assert main(args) == 2, args
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and needle in err, (args, err)


@pytest.mark.parametrize("address", ["foo", "http://127.0.0.1:8786", "tcp://127.0.0.1", "tcp:/x:1"])
def test_a_scheduler_address_that_is_not_tcp_host_port_is_refused_before_the_folder_is_made(tmp_path, capsys,
                                                                                           address):
    from trajopt.cli import main

    assert main(["suite", str(SMOKE), "--out", str(tmp_path / "w"), "--scheduler", address]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--scheduler must be a Dask scheduler address tcp://HOST:PORT" in err, err
    assert not (tmp_path / "w").exists()


def test_a_service_that_accepts_the_connection_and_never_answers_is_a_timeout_not_a_hang(monkeypatch):
    """Client's own timeout bounds the TCP connection, not the handshake: such a service held the suite (and SIGTERM)
    until it closed (110 s). The connection is given SCHEDULER_ANSWER_S (here 1 s)."""
    import socket
    import time

    from trajopt.bench.suite import runner

    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(1)
    monkeypatch.setattr(runner, "SCHEDULER_ANSWER_S", 1.0)
    t0 = time.perf_counter()
    try:
        with pytest.raises(TimeoutError, match="no answer within 1 s: not a Dask scheduler"):
            runner._connect(f"tcp://127.0.0.1:{server.getsockname()[1]}")
    finally:
        server.close()
    assert time.perf_counter() - t0 < 5.0


def test_a_folder_holding_another_suites_store_is_refused(tmp_path, smoke):
    """Another suite's store was resumed: its rows were reported beside this suite's, with task names that repeat
    (irb6-0000), so the optima and the ratios could come from the other suite."""
    from trajopt.bench.suite.runner import run_suite

    with Store(tmp_path / "store.sqlite") as s:
        s.set_meta("suite", "another")
    with pytest.raises(InvalidInputError, match=f"holds the store of suite 'another', not {smoke.name!r}; give "
                                                "another folder, or --force"):
        run_suite(smoke, tmp_path, progress=lambda *a, **k: None)
    with Store(tmp_path / "store.sqlite") as s:
        assert s.keys() == set() and s.meta()["suite"] == "another"  # refused, not overwritten


def test_the_suite_tables_and_plots_name_a_frame_they_cannot_read():
    """``same_deviation_table("a/path")`` returned an empty table, ``headline_table`` of an empty frame and the plots
    of a frame without columns raised KeyError."""
    import pandas as pd

    from trajopt.bench.plotting import plot_time_vs_deviation
    from trajopt.bench.suite.plots import plot_ratio_ecdf
    from trajopt.bench.suite.report import (
        JOB_COLUMNS,
        SUMMARY_COLUMNS,
        headline_table,
        same_deviation_table,
        summary_table,
    )

    empty = pd.DataFrame(columns=list(JOB_COLUMNS))
    assert list(headline_table(empty).columns) == ["robot", "compared_in", "method", "n_ratio", "ratio_median",
                                                   "ratio_p90", "success_rate"]
    assert len(headline_table(empty)) == 0 and tuple(summary_table(empty).columns) == SUMMARY_COLUMNS
    for call, needle in ((lambda: same_deviation_table("a/path"), "same_deviation_table: expected a pandas DataFrame"),
                         (lambda: summary_table(pd.DataFrame()), "summary_table: the table has no column robot"),
                         (lambda: plot_ratio_ecdf(pd.DataFrame({"x": [1]})), "suite plot: the table has no column"),
                         (lambda: plot_time_vs_deviation(pd.DataFrame()), "plot_time_vs_deviation (a sweep's table): "
                                                                          "the table has no column max_deviation_cm")):
        with pytest.raises(InvalidInputError, match=re.escape(needle)):
            call()


def test_a_store_resumed_under_another_configuration_reports_that_configurations_jobs_only(tmp_path, smoke):
    """A suite file changed under the same name (its generator's seed 14 -> 15) and resumed into the same folder:
    suite-report read every stored row, and the two seeds' different tasks have the same name (irb6-0000), so T*
    was the shorter over two tasks (campaign 5: ap_listing's ratio 1.932 instead of 1.348)."""
    from trajopt.bench.suite.runner import run_suite
    from trajopt.bench.suite.store import load_jobs

    methods = tuple(m for m in smoke.methods if m.key in ("ap_listing", "casadi_free"))
    first = replace(smoke, generators=(replace(smoke.generators[0], n_tasks=1),), methods=methods)
    second = replace(first, generators=(replace(first.generators[0], seed=15),))
    old, new = expand_jobs(first), expand_jobs(second)
    assert {j.task_id for j in old} == {j.task_id for j in new} == {"irb6-0000"}
    assert not {j.key for j in old} & {j.key for j in new}
    durations_s = {(0, "casadi_free"): 0.5, (0, "ap_listing"): 1.0, (1, "casadi_free"): 0.8, (1, "ap_listing"): 1.2}
    with Store(tmp_path / "store.sqlite") as s:  # the first configuration's rows, then the second's: nothing to run
        for n, jobs in enumerate((old, new)):
            for j in jobs:
                d = durations_s[(n, j.entry)]
                assert s.add(j, {"status": "ok", "duration_s": d, "duration_feasible_s": d,
                                 "compared_in": j.compared_in, "compute_time_s": 0.1})
        s.set_meta("suite", first.name)
    assert run_suite(second, tmp_path, progress=lambda *a, **k: None).n_run == 0
    df = load_jobs(tmp_path)
    assert sorted(df["job_key"]) == sorted(j.key for j in new)
    row = df.set_index("method").loc["ap_listing"]
    assert row["t_star_s"] == 0.8 and row["ratio_to_optimum"] == 1.2 / 0.8  # this task's optimum, not 0.5
    with Store(tmp_path / "store.sqlite") as s:
        assert s.count() == 4  # the first configuration's rows are kept (a later run of it resumes from them)


def test_a_store_damaged_in_a_data_page_is_one_error(tmp_path, smoke):
    """Bytes overwritten in the middle of a store (a disk or copy error): the pages Store's opening read were
    intact, and the first query that read a damaged one raised a raw sqlite3.DatabaseError (campaign 5)."""
    from trajopt.bench.suite.store import load_jobs

    jobs = expand_jobs(smoke)
    with Store(tmp_path / "store.sqlite") as s:
        for j in jobs:
            s.add(j, {"status": "ok", "duration_s": 1.0, "duration_feasible_s": 1.0, "compared_in": j.compared_in,
                      "compute_time_s": 0.1, "message": "x" * 3000})  # many pages
    data = bytearray((tmp_path / "store.sqlite").read_bytes())
    assert len(data) > 16 * 4096
    middle = len(data) // 2
    data[middle:middle + 3000] = bytes(range(256)) * 11 + bytes(184)
    (tmp_path / "store.sqlite").write_bytes(bytes(data))
    with pytest.raises(InvalidInputError, match="store.sqlite is not a suite store .database disk image is malformed|"
                                                "store.sqlite is damaged"):
        load_jobs(tmp_path)
