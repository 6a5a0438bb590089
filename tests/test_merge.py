"""python -m pi_jax.merge: runs of other seeds of one config joined into one run directory.

The first tests write small run directories by hand (worked numbers, no compile); the last trains
seed 3 of the tiny config as a part and joins it to the tiny 2-seed run.
"""

import json

import numpy as np
import pytest
from conftest import assert_same_bits, error_line

from pi_jax import config as config_lib
from pi_jax.merge import main as merge_main
from pi_jax.run.directory import CSV_COLUMNS, CSV_HEADER, read_metrics, read_summary, write_config, write_json
from pi_jax.run.merge import merge_runs, part_dirs

UPDATES = 2


def write_part(run_dir, first_seed, seeds, finals, evaluated=True, **changes):
    """A completed run directory of the tiny config's seeds first_seed.. with final rewards
    `finals`, average rewards finals - 1, MJX returns 10 * final and Gymnasium returns 9 * final."""
    config = config_lib.load("tiny").replace(first_seed=first_seed, seeds=seeds, **changes)
    run_dir.mkdir(parents=True)
    write_config(run_dir, config)
    rows = []
    for update in range(1, UPDATES + 1):
        for seed in config.seed_numbers:
            values = {name: "0" for name in CSV_COLUMNS}
            values.update(update=update, env_steps=64 * update, seed=seed, episode_return=100 * update + seed)
            rows.append(",".join(str(values[name]) for name in CSV_COLUMNS) + "\n")
    (run_dir / "metrics.csv").write_text(CSV_HEADER + "".join(rows))
    per_seed = {str(s): {"average_reward": f - 1.0, "final_reward": f} for s, f in zip(config.seed_numbers, finals)}
    write_json(
        run_dir / "summary.json",
        {
            "status": "completed",
            "env": config.env,
            "policy": config.policy,
            "algorithm": "ppo",
            "backend": "mjx",
            "seeds": config.seed_numbers,
            "updates": UPDATES,
            "env_steps_per_seed": UPDATES * config.steps_per_update,
            "wall_seconds": 100.0,
            "compile_seconds": 20.0,
            "env_steps_per_second": 10.0 * seeds,  # of the last segment
            "segments": [  # stopped after update 1, resumed
                {"first_update": 1, "last_update": 1, "env_steps_per_second": 5.0 * seeds},
                {"first_update": 2, "last_update": 2, "env_steps_per_second": 10.0 * seeds},
            ],
            "peak_memory_mb": 500.0 + seeds,
            "versions": {"jax": "0.10.1"},
            "param_counts": {"policy": 10, "value": 5},
            "per_seed": per_seed,
            "mean": {},
        },
    )
    if evaluated:
        by_seed = {str(s): {"mean": 10.0 * f, "std": 1.0} for s, f in zip(config.seed_numbers, finals)}
        gym = {str(s): {"mean": 9.0 * f, "std": 2.0} for s, f in zip(config.seed_numbers, finals)}
        write_json(
            run_dir / "eval.json",
            {
                "env": config.env,
                "policy": config.policy,
                "checkpoint_update": UPDATES,
                "env_steps_per_seed": UPDATES * config.steps_per_update,
                "episodes_per_seed": 10,
                "deterministic": True,
                "seeds": config.seed_numbers,
                "branches": {"all": {"per_seed": by_seed, "mean": 0.0, "std": 0.0}},
                "gymnasium": {"task": "Gym-v0", "per_seed": gym, "mean": 0.0, "std": 0.0},
            },
        )
    return run_dir


def test_merge_joins_the_parts_seeds_with_their_means_recomputed(tmp_path):
    parts = [
        write_part(tmp_path / "b", 3, 2, [30.0, 40.0]),  # given out of order: merged by first seed
        write_part(tmp_path / "a", 1, 2, [10.0, 20.0]),
        write_part(tmp_path / "c", 5, 1, [50.0]),
    ]
    out = tmp_path / "cells" / "cell"
    summary = merge_runs(parts, out)

    config = config_lib.load_saved(out / "config.yaml")
    assert (config.first_seed, config.seeds) == (1, 5)
    assert config.replace(seeds=2) == config_lib.load("tiny")  # nothing else changed
    rows = [(int(r["update"]), int(r["seed"]), r["episode_return"]) for r in read_metrics(out)]
    assert rows == [(u, s, 100.0 * u + s) for u in (1, 2) for s in (1, 2, 3, 4, 5)]

    assert read_summary(out) == json.loads(json.dumps(summary))
    assert summary["seeds"] == [1, 2, 3, 4, 5]
    assert summary["mean"] == {"final_reward": 30.0, "average_reward": 29.0}
    assert summary["per_seed"]["4"] == {"average_reward": 39.0, "final_reward": 40.0}
    assert summary["wall_seconds"] == 300.0 and summary["compile_seconds"] == 60.0
    # each of the 3 parts ran update 1 at 5 env steps/s per seed and update 2 at 10, so each took
    # 64 x (1/5 + 1/10) seconds, one after another, for 5 seeds x 2 updates x 64 steps in all
    assert config.steps_per_update == 64
    assert summary["env_steps_per_second"] == pytest.approx(5 * 2 * 64 / (3 * 64 * (1 / 5 + 1 / 10)))
    assert summary["peak_memory_mb"] == 502.0 and summary["latest_checkpoint"] is None
    assert [p["seeds"] for p in summary["parts"]] == [[1, 2], [3, 4], [5]]
    assert part_dirs(out) == [out / "../../a", out / "../../b", out / "../../c"]

    evaluation = json.loads((out / "eval.json").read_text())
    assert evaluation["seeds"] == [1, 2, 3, 4, 5] and evaluation["checkpoint_update"] == UPDATES
    mjx = evaluation["branches"]["all"]
    assert list(mjx["per_seed"]) == ["1", "2", "3", "4", "5"] and mjx["per_seed"]["5"]["mean"] == 500.0
    assert (mjx["mean"], mjx["std"]) == pytest.approx((300.0, np.std([100, 200, 300, 400, 500])))
    assert evaluation["gymnasium"]["task"] == "Gym-v0" and evaluation["gymnasium"]["mean"] == pytest.approx(270.0)
    assert not list(tmp_path.glob("cells/.*"))  # nothing left of the folder it was built in


@pytest.mark.parametrize(
    "second, message",
    [
        (dict(first_seed=2, seeds=2, finals=[1.0, 2.0]), "more than one part trained seed(s) 2"),
        (dict(first_seed=4, seeds=1, finals=[1.0]), "no part trained seed(s) 3"),
        (dict(first_seed=3, seeds=1, finals=[1.0], learning_rate=1e-3), "learning_rate is 0.001 there"),
        (dict(first_seed=3, seeds=1, finals=[1.0], evaluated=False), "has no eval.json where other parts have one"),
    ],
)
def test_merge_refuses_parts_that_do_not_make_one_run(tmp_path, capsys, second, message):
    first = write_part(tmp_path / "a", 1, 2, [10.0, 20.0])
    other = write_part(tmp_path / "b", **second)
    out = tmp_path / "out"
    assert message in error_line(merge_main, [str(first), str(other), "--out", str(out)], capsys)
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == ["a", "b"]


def test_merge_refuses_an_unfinished_part_and_an_existing_out(tmp_path, capsys):
    first = write_part(tmp_path / "a", 1, 2, [10.0, 20.0])
    other = write_part(tmp_path / "b", 3, 1, [1.0])
    summary = json.loads((other / "summary.json").read_text())
    write_json(other / "summary.json", {**summary, "status": "interrupted"})
    args = [str(first), str(other), "--out", str(tmp_path / "out")]
    assert "only completed runs merge (status 'interrupted')" in error_line(merge_main, args, capsys)
    existing = error_line(merge_main, [str(first), "--out", str(other)], capsys)
    assert f"{str(other)!r} exists; merge writes a new run directory" in existing


@pytest.mark.slow  # trains seed 3 of the tiny config (one more compile)
def test_a_trained_part_joins_the_tiny_run_and_its_policies_load_from_the_merge(tiny_config, tiny_run, tmp_path):
    from pi_jax.evaluation.policy import load_seeds
    from pi_jax.run.experiment import train

    run_dir, _, _ = tiny_run
    part = tmp_path / "seed-3"
    _, part_summary = train(tiny_config.replace(seeds=1, first_seed=3), part, progress=False, tensorboard=False)
    assert part_summary["seeds"] == [3] and list(part_summary["per_seed"]) == ["3"]
    assert {int(r["seed"]) for r in read_metrics(part)} == {3}

    out = tmp_path / "merged"
    assert merge_main([str(run_dir), str(part), "--out", str(out)]) == 0
    rows = read_metrics(out)
    assert [(int(r["update"]), int(r["seed"])) for r in rows] == [(u, s) for u in (1, 2, 3, 4) for s in (1, 2, 3)]
    assert [r for r in rows if r["seed"] != 3] == read_metrics(run_dir)  # the 2-seed run's rows, unchanged

    config, step, tree = load_seeds(out)
    assert (config.seeds, step) == (3, tiny_config.num_updates)
    assert_same_bits(jax_slice(tree, 0, 2), load_seeds(run_dir)[2])
    assert_same_bits(jax_slice(tree, 2, 3), load_seeds(part)[2])


def jax_slice(tree, start, stop):
    import jax

    return jax.tree.map(lambda x: x[start:stop], tree)
