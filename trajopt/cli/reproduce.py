"""``trajopt reproduce --out DIR``: the thesis benchmark on the built-in IRB-6 task (the main job)."""

from __future__ import annotations


def _cmd_reproduce(args) -> int:
    from ..bench.reproduce import run_reproduce

    rows = [r.strip() for r in args.rows.split(",")] if args.rows else None
    df = run_reproduce(args.out, rows=rows, quick=args.quick, figures=not args.no_figures)
    print()
    print(df[["row", "constraint_set", "duration_s", "ratio_to_optimum", "max_deviation_cm", "peak_torque_ratio",
              "peak_speed_ratio", "verdict"]].to_string(index=False, max_colwidth=50))
    return 0 if all(not str(v).startswith("ERROR") for v in df["verdict"]) else 1


def register(subparsers) -> None:
    """Add the ``reproduce`` subcommand."""
    p = subparsers.add_parser("reproduce", help="run every method on the thesis task; write table, trajectories, "
                                                "figures")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--rows", default="", help="comma-separated row keys (default: all)")
    p.add_argument("--quick", action="store_true", help="short configuration (coarser grids), for tests")
    p.add_argument("--no-figures", action="store_true", help="skip the figures")
    p.set_defaults(func=_cmd_reproduce)
