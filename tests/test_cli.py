"""train.py: bad input fails fast with one line and status 2; a tiny run writes the run directory."""

import csv
import json
import math
import os
import pathlib
import subprocess
import sys

import pytest
import yaml
from conftest import error_line

from pi_jax.run.directory import DIAGNOSTIC_COLUMNS
from pi_jax.train import main

ROOT = pathlib.Path(__file__).resolve().parent.parent


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--env", "pong"], "unknown env 'pong'; valid envs: Hopper-v5, Walker2d-v5"),
        (["--policy", "gru"], "unknown policy 'gru'; valid policies: pi, mlp, scn, linear, nonlinear, lstm"),
        (["--seeds", "0"], "seeds must be at least 1"),
        (["--first-seed", "0"], "first_seed must be at least 1"),
        (["--steps", "0"], "total_steps must be at least 1"),
        (["--set", "num_envs=24"], "num_envs (24) must be divisible by num_minibatches (32)"),
        (["--set", "learning_rat=1"], "unknown config key 'learning_rat'"),
        (["--config", "/no/such/file.yaml"], "cannot read config file '/no/such/file.yaml'"),
        (["--algo", "trpo"], "unknown algorithm 'trpo'; valid algorithms: ppo, acktr"),
        (["--algo", "acktr", "--set", "kfac_kl_clip=0"], "kfac_kl_clip must be positive"),
        (["--stall-min", "-1"], "--stall-min must be a number of minutes, 0 or more, got -1.0"),
        (["--max-stalls", "-2"], "--max-stalls must be 0 or more, got -2"),
    ],
)
def test_bad_input_exits_2_with_one_line(argv, message, capsys):
    assert message in error_line(main, argv, capsys)


@pytest.mark.parametrize(
    "text, steps", [("3e6", 3_000_000), ("2_000_000", 2_000_000), ("2000000", 2_000_000), ("2.5e3", 2500)]
)
def test_steps_are_read_as_people_write_them(text, steps):
    from pi_jax.train import build_parser, config_from_args

    assert config_from_args(build_parser().parse_args(["--steps", text])).total_steps == steps


@pytest.mark.parametrize("text", ["1e-3", "2.5", "two", "inf"])
def test_steps_that_are_not_a_whole_number_are_refused(text, capsys):
    err = error_line(main, ["--steps", text], capsys)
    assert f"--steps expects a whole number of env steps (2000000, 2_000_000 or 2e6), got '{text}'" in err


def test_the_watcher_runs_the_same_run_unwatched_and_continues_it_with_the_same_flags(tmp_path):
    """train.py's training process gets the run as asked, with the run directory chosen once,
    and is continued after a stall by a --resume with the same flags (no --from-update)."""
    from pi_jax.train import build_parser, choose_run, training_commands

    args = build_parser().parse_args(["--policy", "mlp", "--first-seed", "3", "--set", "num_envs=64", "--no-progress"])
    _, run_dir = choose_run(args)
    new = training_commands(args, run_dir)
    train = [sys.executable, "-m", "pi_jax.train", "--policy", "mlp", "--first-seed", "3"]
    train += ["--set", "num_envs=64", "--no-progress"]
    assert new.fresh and new.first == [*train, "--stall-min", "0", "--run-dir", str(run_dir)]
    assert new.again == [*train, "--stall-min", "0", "--resume", str(run_dir)]

    args = build_parser().parse_args(["--resume", "runs/x", "--from-update", "4", "--steps", "3e6"])
    resumed = training_commands(args, pathlib.Path("runs/x"))
    again = [sys.executable, "-m", "pi_jax.train", "--steps", "3e6", "--stall-min", "0", "--resume", "runs/x"]
    assert not resumed.fresh and resumed.first == [*again, "--from-update", "4"] and resumed.again == again


def test_existing_run_dir_is_refused(tmp_path, capsys):
    (tmp_path / "metrics.csv").write_text("precious\n")
    assert "already exists" in error_line(main, ["--run-dir", str(tmp_path)], capsys)
    assert (tmp_path / "metrics.csv").read_text() == "precious\n"


@pytest.mark.slow
def test_bad_input_fails_before_importing_jax():
    """The error comes from the real script, fast: nothing is compiled or even imported."""
    code = (
        "import sys, runpy; sys.argv = ['train.py', '--env', 'pong']\n"
        "try:\n  runpy.run_path('train.py', run_name='__main__')\n"
        "except SystemExit as e:\n  print('jax' in sys.modules, e.code)"
    )
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert out.stdout.split() == ["False", "2"], out.stderr


@pytest.mark.slow
def test_tiny_run_writes_config_metrics_summary_and_tensorboard(tiny_config, tmp_path):
    run_dir = tmp_path / "run"
    proc = subprocess.run(
        [sys.executable, "train.py", "--config", "tiny", "--run-dir", str(run_dir), "--no-progress"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
        env={**os.environ},
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    # mujoco-mjx's probe for Warp and XLA's AOT-loader feature check are silenced (pi_jax.console.quiet).
    assert "Failed to import" not in proc.stdout + proc.stderr
    assert "cpu_aot_loader" not in proc.stderr

    saved = yaml.safe_load((run_dir / "config.yaml").read_text())
    assert saved == tiny_config.to_dict()

    with open(run_dir / "metrics.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    c = tiny_config
    assert len(rows) == c.num_updates * c.seeds
    assert [(int(r["update"]), int(r["seed"])) for r in rows] == [
        (u, s) for u in range(1, c.num_updates + 1) for s in range(1, c.seeds + 1)
    ]
    assert int(rows[-1]["env_steps"]) == c.env_steps_per_seed
    for column in ("episode_return", "episode_length", "loss", "policy_loss", "value_loss", "entropy"):
        assert all(math.isfinite(float(r[column])) for r in rows if r["episodes"] != "0"), column
    # What each update did, branch by branch: PI has all three branches, so nothing is empty.
    for column in DIAGNOSTIC_COLUMNS:
        assert all(math.isfinite(float(r[column])) and float(r[column]) >= 0 for r in rows), column
    assert all(float(r["kl_past_target"]) <= 1 for r in rows)
    assert all(float(r[f"update_norm_{group}"]) > 0 for r in rows for group in ("linear", "nonlinear", "lstm"))

    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["status"] == "completed"
    assert (summary["env"], summary["policy"], summary["seeds"]) == ("brax-inverted_pendulum", "pi", [1, 2])
    assert summary["env_steps_per_seed"] == c.env_steps_per_seed
    assert summary["env_steps_per_second"] > 0 and summary["compile_seconds"] > 0
    assert summary["lstm_loops"] in ("cpu kernel", "xla") and summary["lstm_loops_reason"]
    assert f"LSTM loops: {summary['lstm_loops']} ({summary['lstm_loops_reason']})" in proc.stdout + proc.stderr
    assert summary["param_counts"]["policy"] > summary["param_counts"]["value"] > 0
    # average_reward is the mean of each seed's learning curve from metrics.csv.
    for seed in ("1", "2"):
        curve = [float(r["episode_return"]) for r in rows if r["seed"] == seed and r["episode_return"]]
        assert summary["per_seed"][seed]["average_reward"] == pytest.approx(sum(curve) / len(curve), rel=1e-5)
        assert 0 < summary["per_seed"][seed]["final_reward"] <= 1000  # brax's time limit
    assert summary["mean"]["average_reward"] == pytest.approx(
        (summary["per_seed"]["1"]["average_reward"] + summary["per_seed"]["2"]["average_reward"]) / 2
    )
    assert len(list((run_dir / "tensorboard").glob("seed_*/events.out.tfevents.*"))) == 2


def test_algo_acktr_starts_from_its_preset_unless_a_config_is_given():
    from pi_jax.train import build_parser, config_from_args

    acktr = config_from_args(build_parser().parse_args(["--algo", "acktr"]))
    assert (acktr.algorithm, acktr.learning_rate, acktr.entropy_coef) == ("acktr", 0.25, 0.01)
    on_paper = config_from_args(build_parser().parse_args(["--algo", "acktr", "--config", "paper"]))
    assert (on_paper.algorithm, on_paper.learning_rate) == ("acktr", 3e-4)
    assert config_from_args(build_parser().parse_args([])).algorithm == "ppo"


def test_a_preset_that_names_a_base_loads_over_it_and_bad_bases_are_one_line(tmp_path, capsys):
    """`balanced` is `base: paper` and one change; a base that does not exist, that is not a
    name, or a chain of bases that comes back to its start: one line and exit 2, before any
    compile."""
    from pi_jax import config as config_lib

    balanced, paper = config_lib.load("balanced"), config_lib.load("paper")
    assert balanced == paper.replace(lstm_learning_rate_scale=0.3)
    (tmp_path / "mine.yaml").write_text("base: balanced\nnum_epochs: 4\n")  # a base that has a base
    mine = config_lib.load(tmp_path / "mine.yaml")
    assert mine == balanced.replace(num_epochs=4)
    (tmp_path / "orphan.yaml").write_text("base: no_such_preset\n")
    (tmp_path / "number.yaml").write_text("base: 3\n")
    (tmp_path / "a.yaml").write_text("base: b.yaml\nnum_epochs: 2\n")
    (tmp_path / "b.yaml").write_text("base: a.yaml\n")
    cases = {
        "orphan.yaml": "base 'no_such_preset': cannot read config file 'no_such_preset': no such file",
        "number.yaml": "base must name a preset or a config file, got 3",
        "a.yaml": "its bases run in a circle (a.yaml -> b.yaml -> a.yaml)",
    }
    for name, message in cases.items():
        assert message in error_line(main, ["--config", str(tmp_path / name)], capsys)
