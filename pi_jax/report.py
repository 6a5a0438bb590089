"""Learning curves and a Table-1 report from run directories.

    python -m pi_jax.report RUN_DIR [RUN_DIR ...] [--out DIR] [--paper] [--smooth STEPS] [--band std|iqm]
                            [--updates FIRST-LAST] [--readme FILE ...]

writes DIR/learning_curves.png (one panel per env, one colour per policy: each seed's
curve smoothed, then the mean over seeds as a line and +- one standard deviation over
seeds as a band, or with `--band iqm` the IQM over seeds and its 95% bootstrap CI),
DIR/table1.md and DIR/table1.csv (rows: tasks; columns: average and final reward
per policy, mean +- std over seeds), DIR/aggregate.md and DIR/aggregate.png (normalised
scores across tasks: IQM, mean and P(PI > rival) with stratified-bootstrap CIs;
pi_jax.analysis.aggregate_report), DIR/evaluation.md where runs have an eval.json (each run's
evaluation, branch by branch; pi_jax.analysis.evaluation_report), DIR/branches.md where a PI run's
branches were evaluated alone (each branch's share of the whole policy's gain over an untrained
one, and beside the same branch trained alone; pi_jax.analysis.branch_report), DIR/updates.md (how large the
updates of FIRST-LAST were, default 200-600: KL, clipping, each branch's update; pi_jax.analysis.update_sizes),
DIR/kl.md (their KL and clipping alone, a column per policy), DIR/learners.md where a policy has
runs under PPO and another learner (each as a share of PPO's; pi_jax.analysis.learners), and prints
the tables and any notes.
`--paper` adds the paper's Table-1 value after each of ours (pi_jax/data/paper_table1.csv:
a column of its own in the CSV, in parentheses in the markdown)
and counts, metric by metric, the tasks on which PI beats SCN and MLP in both.
In the markdown table, PI's value is in bold where it beats every other policy shown.
Runs of one policy whose configs differ (an ablation) are labelled by the keys they change,
"pi[lstm_layers=2]", or by the preset they equal, "pi[balanced]" (`with_variant_labels`).
`--readme FILE` (as often as needed) copies the new tables into FILE's generated blocks
(pi_jax.analysis.generated_blocks), so that a document's results are always the report's.

The pieces are in pi_jax.analysis: `runs` (reading and labelling runs), `tables`, `claims`,
`curves`, `aggregate_report`, `evaluation_report`, `branch_report`, and `report.write_report`, which writes them all.
"""

from __future__ import annotations

import argparse
import pathlib
import sys

import pi_jax
from pi_jax.analysis import generated_blocks
from pi_jax.analysis.curves import BANDS
from pi_jax.analysis.report import write_report
from pi_jax.analysis.tables import markdown_table
from pi_jax.analysis.update_sizes import WINDOW, parse_window
from pi_jax.config import ConfigError, step_count
from pi_jax.errors import UserError, exit_with_error


def main(argv: list[str] | None = None) -> int:
    pi_jax.setup()  # before jax starts: XLA's CPU flags, MuJoCo's GL backend, the stderr filter
    parser = argparse.ArgumentParser(prog="python -m pi_jax.report", description=__doc__.splitlines()[0])
    parser.add_argument("run_dirs", nargs="+", metavar="RUN_DIR")
    parser.add_argument("--out", default="report", help="output folder (default: ./report)")
    parser.add_argument("--paper", action="store_true", help="add the paper's Table-1 values beside ours")
    parser.add_argument(
        "--readme",
        metavar="FILE",
        action="append",
        default=[],
        help="also copy the new tables into FILE's '<!-- generated from OUT/... -->' blocks (may be repeated)",
    )
    parser.add_argument(
        "--smooth",
        metavar="STEPS",
        help="smooth each seed's curve over this many env steps, e.g. 50000 or 5e4 (default: 1/40 of the "
        "longest run; 0: raw curves)",
    )
    parser.add_argument(
        "--band",
        choices=BANDS,
        default="std",
        help="curves: mean with a +-1 std band over seeds (default), or IQM with its 95%% bootstrap CI",
    )
    parser.add_argument(
        "--updates",
        metavar="FIRST-LAST",
        default="-".join(map(str, WINDOW)),
        help="updates.md: the updates to average (default: %(default)s)",
    )
    parser.add_argument(
        "--improvement",
        metavar="POLICY",
        action="append",
        help="aggregate.md: the probability that POLICY (a label such as pi or 'pi[balanced]') beats each "
        "other policy; may be repeated (default: pi)",
    )
    args = parser.parse_args(argv)
    try:
        update_window = parse_window(args.updates)
        smooth = None if args.smooth is None else float(step_count(args.smooth, "--smooth"))
        if smooth is not None and smooth < 0:
            raise ConfigError(f"--smooth must be 0 or more env steps, got {args.smooth!r}")
        for document in args.readme:
            if not pathlib.Path(document).is_file():
                raise UserError(f"--readme: no such file: {document}")
        result = write_report(
            args.run_dirs,
            args.out,
            paper=args.paper,
            smooth=smooth,
            band=args.band,
            update_window=update_window,
            improvement=args.improvement or ["pi"],
        )
        tables = {result["markdown"]} | ({pathlib.Path(args.out) / "aggregate.md"} if result["aggregates"] else set())
        optional = ("evaluation", "branches", "updates", "kl", "learners", "peers")
        tables |= {result[name] for name in optional if result[name]}
        refreshed = {document: generated_blocks.refresh(document, tables) for document in args.readme}
    except UserError as error:
        exit_with_error(parser, error)
    print(markdown_table(result["table"]), end="")
    for claim in result["claims"]:
        print(claim)
    for note in result["notes"]:
        print(f"note: {note}")
    written = [result["png"], result["markdown"], result["csv"]]
    if result["aggregates"]:
        print((pathlib.Path(args.out) / "aggregate.md").read_text().split("\nNote: ")[0], end="")
        written += [pathlib.Path(args.out) / name for name in ("aggregate.md", "aggregate.png")]
    written += [result[name] for name in ("evaluation", "branches") if result[name]]
    if result["updates"]:
        written += [result["updates"], result["kl"]]
    if result["learners"]:
        print(result["learners"].read_text(), end="")
        written.append(result["learners"])
    if result["peers"]:
        written.append(result["peers"])
    print("written: " + ", ".join(map(str, written)))
    for document, blocks in refreshed.items():
        print(f"refreshed in {document}: " + ", ".join(blocks))
    return 0


if __name__ == "__main__":
    sys.exit(main())
