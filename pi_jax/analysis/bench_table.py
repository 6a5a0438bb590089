"""`python -m pi_jax.bench`'s results (its JSON) as one markdown table, a row per task and base
config: physics alone in each layout measured, the trainer, one update's acting and learning, and
the trainer's compile (`bench_table`; `python -m pi_jax.bench --table JSON ...`).
"""

from __future__ import annotations

import json
import pathlib
from collections.abc import Sequence

from pi_jax.analysis.markdown import table_lines
from pi_jax.errors import UserError


def read_results(paths: Sequence[str | pathlib.Path]) -> list[dict]:
    """Every result in the bench JSON files (one object or a list each), in the files' order;
    UserError (one line) for a file that is not a bench's."""
    results = []
    for path in paths:
        try:
            data = json.loads(pathlib.Path(path).read_text())
        except (OSError, ValueError) as error:
            raise UserError(f"--table: cannot read {path}: {error}") from None
        for result in data if isinstance(data, list) else [data]:
            if not isinstance(result, dict) or "trainer" not in result:
                raise UserError(f"--table: {path} does not hold python -m pi_jax.bench results")
            results.append(result)
    return results


def bench_table(results: Sequence[dict]) -> str:
    """A markdown table of `results`: env steps/s of physics alone in each layout any result
    measured (random actions; "5x32 on 2 devices": 5 groups of 32 envs, one after another on each
    of 2 devices) and of the trainer, then one update's acting / learning seconds and the
    trainer's compile seconds; a `config` and a `physics` column where the results have several
    (results from before C MuJoCo name no physics: MJX)."""
    layouts = list(dict.fromkeys(name for r in results for name in r["physics_env_steps_per_second"]))
    several = len({r.get("config") for r in results}) > 1
    physics_column = len({r.get("physics") for r in results}) > 1
    header = ["task", *(["config"] if several else []), *(["physics"] if physics_column else [])]
    header += [f"physics {name}" for name in layouts]
    gflops = any("learning_gflop_per_second" in r["trainer"] for r in results)
    ratio = any(r.get("trainer_vs_physics_at_trainer_layout") for r in results)
    header += ["trainer", *(["trainer / physics"] if ratio else []), "acting / learning per update"]
    header += [*(["learning GFLOP/s"] if gflops else []), "compile"]
    rows = []
    for r in results:
        physics = r["physics_env_steps_per_second"]
        trainer = r["trainer"]
        rows.append(
            [
                r["env"],
                *([r.get("config", "")] if several else []),
                *([r.get("physics") or "mjx"] if physics_column else []),
                *(f"{physics[name]:,.0f}" if name in physics else "" for name in layouts),
                f"{trainer['env_steps_per_second']:,.0f}",
                *([_share(r.get("trainer_vs_physics_at_trainer_layout"))] if ratio else []),
                f"{trainer['acting_seconds_per_update']:.2f} s / {trainer['learning_seconds_per_update']:.2f} s",
                *([_number(trainer.get("learning_gflop_per_second"))] if gflops else []),
                f"{trainer['compile_seconds']:.0f} s",
            ]
        )
    notes = [
        *(["trainer / physics: the trainer's rate over physics alone in the trainer's own layout"] if ratio else []),
        *(["learning GFLOP/s: the learning phase's FLOPs (pi_jax.models.flops) over its seconds"] if gflops else []),
    ]
    setups = dict.fromkeys(f"{r['policy']}, {r['seeds']} seeds x {r['envs_per_seed']} envs" for r in results)
    return (
        "\n".join(table_lines(header, rows))
        + f"\n\nEnv steps per second, all seeds together ({'; '.join(setups)}); each the fastest of three calls "
        "(python -m pi_jax.bench). A dash: a layout not measured for that task."
        + "".join(f" {note}." for note in notes)
        + "\n"
    )


def _share(value: float | None) -> str:
    return "" if value is None else f"{value:.0%}"


def _number(value: float | None) -> str:
    return "" if value is None else f"{value:.0f}"
