"""Check a campaign's store against the status contract (issue 16) and write ``DIR/check.md``.

    python experiments/reliability/check.py experiments/reliability/irb6 [more suite folders]

Per robot, comparison set and method entry: jobs, statuses, and four counts that must be zero:

- ``uncaught``: rows the runner recorded as ``crashed`` (an exception no method turned into a status, or a dead
  worker process);
- ``timeout``: jobs past the suite's ``settings.timeout_s`` (a method that hangs);
- ``blamed_input``: ``invalid_input`` rows. A generated task is valid input (its points are drawn inside the
  limits, its poses from reachable configurations, its obstacles away from its points), so such a row is an
  internal failure reported as the user's (the one seen: NaN sides of a free knot, ``q must be finite``);
- ``ok_failing_contract``: ok rows breaking the contract (:func:`trajopt.bench.suite.report.summary_table`):
  for the methods that hold their limits (TOPP-RA, convex TOPP, CasADi, ap_plus) an ok trajectory the shared
  validator refuses as it is; for AP and ILA (compared after the uniform time scaling) one no scaling makes pass.

Exit status 1 if any count is not zero, or a folder holds no complete run (jobs missing from the store).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from trajopt.bench.suite.report import markdown_table, summary_table
from trajopt.bench.suite.store import load_jobs
from trajopt.cli import one_line
from trajopt.cli.arguments import existing_folder
from trajopt.core.errors import InvalidInputError, TrajoptError
from trajopt.core.files import atomic_write_text


def check(folder: Path) -> tuple[bool, str]:
    """(contract kept, Markdown report) for one suite folder."""
    df = load_jobs(folder)
    if df.empty:
        raise InvalidInputError(f"{folder}: no job is stored yet; run the suite first")
    try:
        n_expected = json.loads((folder / "suite.json").read_text(encoding="utf-8")).get("n_jobs")
    except (OSError, ValueError, AttributeError) as exc:  # missing, unreadable, not JSON, not an object
        raise InvalidInputError(f"{folder / 'suite.json'}: not the record `trajopt suite` writes ({type(exc).__name__}"
                                "); give the suite folder") from None
    keys = ["robot", "compared_in", "method"]
    counts = (df.assign(uncaught=df["status"] == "crashed", timeout=df["status"] == "timeout",
                        blamed_input=df["status"] == "invalid_input")
              .groupby(keys)[["uncaught", "timeout", "blamed_input"]].sum().astype(int).reset_index())
    table = summary_table(df).merge(counts, on=keys, how="left", validate="one_to_one")
    cols = ["robot", "compared_in", "method", "jobs", "ok", "refusals", "uncaught", "timeout", "blamed_input",
            "ok_failing_contract", "validator_pass_rate", "compute_median_s", "compute_p90_s"]
    bad = int(table[["uncaught", "timeout", "blamed_input", "ok_failing_contract"]].to_numpy().sum())
    complete = n_expected is None or len(df) == n_expected
    crashed = df[df["status"].isin(["crashed", "timeout", "invalid_input"])]
    breaches = []
    lines = [f"# Status contract: `{folder.name}`", "",
             f"- tasks {df['task'].nunique()}, jobs stored {len(df)}" + (f" of {n_expected}" if n_expected else ""),
             f"- uncaught + timeout + blamed_input + ok_failing_contract = {bad}: "
             + ("the contract holds" if bad == 0 and complete else "**the contract is broken**"), "",
             markdown_table(table[cols]), ""]
    if len(crashed):
        lines += ["## Crashed, timed-out or input-blaming jobs", ""]
        lines += [f"- {r.task} {r.method} ({r.compared_in}): {r.status}: {r.message}" for r in crashed.itertuples()]
    for r in table.itertuples():
        if r.ok_failing_contract:
            breaches.append(f"- {r.robot} {r.method} ({r.compared_in}): {r.ok_failing_contract} ok rows break it")
    if breaches:
        lines += ["", "## Contract breaches", "", *breaches]
    return bad == 0 and complete, "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("folders", nargs="+", type=existing_folder, help="suite folders (each holding store.sqlite)")
    args = parser.parse_args(argv)
    ok_all = True
    for folder in args.folders:
        try:
            ok, text = check(folder)
        except TrajoptError as exc:
            print(f"check.py: error: {one_line(str(exc))}", file=sys.stderr)
            return 2
        atomic_write_text(folder / "check.md", text)
        print(text)
        ok_all &= ok
    return 0 if ok_all else 1


if __name__ == "__main__":
    sys.exit(main())
