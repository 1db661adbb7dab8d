"""``trajopt suite CONFIG.toml --out DIR`` and ``trajopt suite-report DIR``: benchmark suites on Dask."""

from __future__ import annotations

from pathlib import Path


def _cmd_suite(args) -> int:
    from ..bench.suite import SuiteConfig, run_suite
    from ..core.errors import InvalidInputError

    if args.workers is not None and args.workers < 1:
        raise InvalidInputError(f"--workers must be >= 1, got {args.workers}")
    if args.resume and args.force:
        raise InvalidInputError("--resume and --force contradict each other: --force starts over")
    config = SuiteConfig.from_toml(args.config)
    text = Path(args.config).read_text(encoding="utf-8")
    if args.rerun is not None and args.force:
        raise InvalidInputError("--rerun and --force contradict each other: --force starts over")
    try:
        run = run_suite(config, args.out, scheduler=args.scheduler, workers=args.workers, force=args.force,
                        config_text=text, progress=lambda *a, **k: print(*a, **k, flush=True), rerun=args.rerun)
    except InvalidInputError as exc:  # an entry's options, a generator's bounds: the message names the suite file
        if str(exc).startswith(("--", str(args.config))):
            raise
        raise InvalidInputError(f"{args.config}: {exc}") from None
    if run.interrupted_by:
        return run.exit_code
    print(f"report: trajopt suite-report {args.out}")
    return 0


def _cmd_suite_report(args) -> int:
    from ..bench.suite.report import write_report

    path = write_report(args.dir, figures=not args.no_figures)
    print(f"wrote {path}")
    return 0


def register(subparsers) -> None:
    """Add the ``suite`` and ``suite-report`` subcommands."""
    p = subparsers.add_parser("suite", help="run a benchmark suite (tasks x methods) on Dask into a resumable store")
    p.add_argument("config", help="suite file (TOML; see experiments/suites/)")
    p.add_argument("--out", required=True, help="suite folder (store.sqlite, jobs.csv, jobs.parquet); an existing "
                                                "suite folder is resumed (from its store, or from its jobs.csv)")
    p.add_argument("--scheduler", default=None, help="address of a running Dask scheduler (tcp://host:8786); "
                                                     "default: a local cluster")
    p.add_argument("--workers", type=int, default=None, help="local worker processes (default: one per core)")
    p.add_argument("--resume", action="store_true", help="skip the jobs already stored (the default when the "
                                                         "folder holds a store)")
    p.add_argument("--force", action="store_true", help="start over: remove the store and exports first")
    p.add_argument("--rerun", metavar="TEXT", default=None,
                   help="run again the stored jobs that are not ok and whose message contains TEXT (after a fix)")
    p.set_defaults(func=_cmd_suite)
    p = subparsers.add_parser("suite-report", help="summarise a suite folder: Markdown tables and PNG figures")
    p.add_argument("dir", help="suite folder written by `trajopt suite`")
    p.add_argument("--no-figures", action="store_true", help="tables only")
    p.set_defaults(func=_cmd_suite_report)


