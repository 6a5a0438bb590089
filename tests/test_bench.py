"""The benchmark keeps working (on a tiny size); it asserts no speed."""

import argparse
import json

import pytest

from pi_jax.bench import bench_configs, main
from pi_jax.config import ConfigError
from pi_jax.models import lstm_path


def test_every_task_is_benched_under_every_base_config_with_the_command_lines_overrides():
    args = argparse.Namespace(
        config=["paper", "acktr_cont"], env=["Hopper-v5", "brax-hopper"], policy="mlp", seeds=3, envs_per_seed=None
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
    assert result["trainer_vs_best_physics"] > 0 and result["peak_memory_mb"] > 0
    # tiny's policy is pi: the LSTM's path and why (the suite asks for the kernel, tests/conftest.py)
    path = lstm_path.choice(8)
    assert (result["trainer"]["lstm_loops"], result["trainer"]["lstm_loops_reason"]) == (path.path, path.reason)
    out = capsys.readouterr().out
    assert "of the best physics-only layout" in out and f"LSTM loops: {path.path} ({path.reason})" in out
