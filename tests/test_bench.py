"""The benchmark keeps working (on a tiny size); it asserts no speed."""

import argparse
import json
import pathlib

import pytest

from pi_jax.analysis.bench_table import bench_table, read_results
from pi_jax.bench import bench_configs, main, physics_layouts
from pi_jax.config import ConfigError
from pi_jax.errors import UserError
from pi_jax.models import lstm_path

SAVED = pathlib.Path(__file__).resolve().parent.parent / "docs" / "results" / "bench-2026-12-17-gymnasium"


def test_the_table_of_saved_results_shows_each_task_and_layout_as_measured(tmp_path):
    results = read_results([SAVED / "hopper-pi.json"])
    lines = bench_table(results).splitlines()
    assert lines[0] == (
        "| task | physics 1x160 | physics 5x32 | physics 5x32 on 2 devices | trainer | trainer / physics "
        "| acting / learning per update | compile |"
    )
    assert lines[2:4] == [  # 3,436 / 4,170 = 82%: the trainer over physics alone in its own layout
        "| Hopper-v5 | 2,430 | 1,790 | 4,170 | 3,436 | 82% | 2.56 s / 0.34 s | 80 s |",
        "| brax-hopper | 16,584 | 13,797 | 20,415 | 12,439 | 61% | 0.51 s / 0.35 s | 42 s |",
    ]
    with_flops = {**results[0], "trainer": {**results[0]["trainer"], "learning_gflop_per_second": 52.04}}
    lines = bench_table([with_flops]).splitlines()
    assert lines[0].endswith("| acting / learning per update | learning GFLOP/s | compile |")
    assert lines[2].endswith("| 2.56 s / 0.34 s | 52 | 80 s |")
    one_device = {**results[0], "config": "acktr", "physics_env_steps_per_second": {"5x32": 1000.0}}
    lines = bench_table([{**results[0], "config": "paper"}, one_device]).splitlines()
    assert lines[0].startswith("| task | config | physics 1x160 |")  # several configs: a column names each
    assert lines[3].startswith("| Hopper-v5 | acktr | – | 1,000 | – |")  # a layout it did not measure
    lines = bench_table([results[0], {**results[0], "physics": "mujoco"}]).splitlines()
    assert lines[0].startswith("| task | physics | physics 1x160 |")  # results from before C MuJoCo: MJX
    assert lines[2].startswith("| Hopper-v5 | mjx |") and lines[3].startswith("| Hopper-v5 | mujoco |")
    (tmp_path / "other.json").write_text('{"env": "hopper"}')
    with pytest.raises(UserError, match="other.json does not hold python -m pi_jax.bench results"):
        read_results([tmp_path / "other.json"])


def test_every_task_is_benched_under_every_base_config_with_the_command_lines_overrides():
    args = argparse.Namespace(
        config=["paper", "acktr_cont"],
        env=["Hopper-v5", "brax-hopper"],
        policy="mlp",
        seeds=3,
        envs_per_seed=None,
        physics=[None],
    )
    configs = bench_configs(argparse.Namespace(**vars(args), set=["num_envs=64"]))
    assert [(name, c.env, c.algorithm) for name, c in configs] == [
        ("paper", "Hopper-v5", "ppo"),
        ("paper", "brax-hopper", "ppo"),
        ("acktr_cont", "Hopper-v5", "acktr"),
        ("acktr_cont", "brax-hopper", "acktr"),
    ]
    assert {(c.policy, c.seeds, c.num_envs) for _, c in configs} == {("mlp", 3, 64)}
    assert configs[2][1].kfac_desired_kl == 0.002  # the base's own values
    args.physics, args.config = ["mujoco", "mjx"], ["paper"]  # both physics for a MuJoCo task, brax's own for brax's
    configs = bench_configs(argparse.Namespace(**vars(args), set=[]))
    assert [(c.env, c.physics) for _, c in configs] == [
        ("Hopper-v5", "mujoco"),
        ("Hopper-v5", "mjx"),
        ("brax-hopper", None),
    ]
    args.config = ["paper", "no_such_preset"]
    with pytest.raises(ConfigError, match="no_such_preset"):
        bench_configs(argparse.Namespace(**vars(args), set=[]))


@pytest.mark.slow  # compiles the trainer
def test_bench_runs_on_a_tiny_size_and_writes_json(tmp_path, capsys):
    out = tmp_path / "bench.json"
    argv = [
        "--config",
        "tiny",
        "--env",
        "brax-inverted_pendulum",
        "--seeds",
        "2",
        "--updates",
        "1",
        "--physics-steps",
        "4",
        "--groups",
        "8",  # all 8 envs in one batch, beside the trainer's layout: two physics programs to compile
        "--set",
        "max_ls_iterations=4",
        "--out",
        str(out),
    ]
    assert main(argv) == 0
    result = json.loads(out.read_text())
    assert result["config"] == "tiny"
    split = " on 2 devices" if result["devices"] == 2 else ""
    assert set(result["physics_env_steps_per_second"]) == {"1x8", f"2x4{split}"}
    assert result["trainer_layout"] == f"2x4{split}"
    assert result["trainer"]["env_steps_per_second"] > 0 and result["trainer"]["compile_seconds"] > 0
    assert result["ls_iterations"] == 4  # the --set override reached the physics
    assert result["trainer"]["acting_seconds_per_update"] > 0
    assert result["trainer"]["learning_seconds_per_update"] > 0
    # PPO: the learning phase's FLOPs, counted from the config, over its seconds
    trainer = result["trainer"]
    assert trainer["learning_gflop_per_second"] == pytest.approx(
        trainer["learning_gflop_per_update"] / trainer["learning_seconds_per_update"]
    )
    assert trainer["learning_gflop_per_update"] > 0
    assert result["trainer_vs_best_physics"] > 0 and result["peak_memory_mb"] > 0
    # tiny's policy is pi: the LSTM's path and why (the suite asks for the kernel, tests/conftest.py)
    path = lstm_path.choice(8)
    assert (result["trainer"]["lstm_loops"], result["trainer"]["lstm_loops_reason"]) == (path.path, path.reason)
    out = capsys.readouterr().out
    assert "of the best physics-only layout" in out and f"LSTM loops: {path.path} ({path.reason})" in out


def test_physics_layouts_step_every_env_and_skip_sizes_that_do_not_divide_them():
    # 5 seeds x 40 envs: 160 does not divide 200, so no "1x160" layout (it would step 160 envs only)
    assert physics_layouts(200, 2, [160, 40]) == {"1x200": (1, 200, 1), "5x40": (5, 40, 1)}
    assert physics_layouts(160, 2, [32, 160]) == {
        "1x160": (1, 160, 1),
        "5x32": (5, 32, 1),
    }
    assert physics_layouts(128, 2, [32]) == {
        "1x128": (1, 128, 1),
        "4x32": (4, 32, 1),
        "4x32 on 2 devices": (4, 32, 2),
    }
