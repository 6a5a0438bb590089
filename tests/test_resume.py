"""Stopping and resuming a run: bitwise the same as one go, and every way a resume is refused
(a contradicting config, no or damaged checkpoints), divergence and SIGTERM."""

import hashlib
import json
import math
import pathlib
import re
import shutil

import jax
import numpy as np
import pytest
from conftest import error_line

import pi_jax
from pi_jax.run.directory import read_metrics
from pi_jax.run.experiment import train
from pi_jax.run.segments import recovered_segments, run_segments
from pi_jax.train import main as train_main

pytestmark = pytest.mark.slow  # trains the tiny config, in-process and as subprocesses


def snapshot(run_dir: pathlib.Path) -> dict:
    """Every file of a run directory with its hash: to show nothing was changed."""
    return {
        str(p.relative_to(run_dir)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(run_dir.rglob("*"))
        if p.is_file()
    }


def without_wall_seconds(path: pathlib.Path) -> list[str]:
    return [line.rsplit(",", 1)[0] for line in path.read_text().splitlines()]


def test_interrupt_and_resume_equals_one_go_bitwise(tiny_run, resumed_run):
    one_go_dir, one_go, one_go_summary = tiny_run
    run_dir, resumed, summary = resumed_run
    assert summary["status"] == "completed" and summary["updates"] == 4
    # Same compiled program from the same restored state: bitwise, not just allclose.
    for a, b in zip(jax.tree.leaves(one_go), jax.tree.leaves(resumed)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    # metrics.csv: no duplicate or missing rows, the same numbers.
    assert without_wall_seconds(run_dir / "metrics.csv") == without_wall_seconds(one_go_dir / "metrics.csv")
    # The Table-1 metrics: the same float32 curve, summed on the host in float64 in another order.
    for seed, metrics in one_go_summary["per_seed"].items():
        for name, value in metrics.items():
            assert summary["per_seed"][seed][name] == pytest.approx(value, rel=1e-12)
    assert sorted(int(p.name) for p in (run_dir / "checkpoints").iterdir() if p.name.isdigit()) == [2, 4]
    # Each process's part is kept: the times add up, the rate is the last part's.
    assert [(s["first_update"], s["last_update"]) for s in summary["segments"]] == [(1, 2), (3, 4)]
    assert [(s["first_update"], s["last_update"]) for s in one_go_summary["segments"]] == [(1, 4)]
    for key in ("wall_seconds", "compile_seconds"):
        assert summary[key] == pytest.approx(sum(s[key] for s in summary["segments"]))
    assert summary["env_steps_per_second"] == summary["segments"][-1]["env_steps_per_second"]


def test_a_summary_from_before_segments_counts_as_one():
    this = {"first_update": 11, "last_update": 20, "wall_seconds": 5.0}
    legacy = {"updates": 10, "wall_seconds": 7.0, "compile_seconds": 2.0, "env_steps_per_second": 9.0, "mean": {}}
    assert run_segments(legacy, [], this, 1) == [
        {"last_update": 10, "wall_seconds": 7.0, "compile_seconds": 2.0, "env_steps_per_second": 9.0},
        this,
    ]
    assert run_segments({"segments": [{"first_update": 1, "last_update": 10}]}, [], this, 1) == [
        {"first_update": 1, "last_update": 10},
        this,
    ]


def rows(clock_per_update: dict[int, float], seeds: int = 2) -> list[dict[str, float]]:
    """metrics.csv rows as read_metrics gives them: one per update and seed."""
    return [
        {"update": float(u), "seed": float(s), "wall_seconds": t}
        for u, t in clock_per_update.items()
        for s in range(1, seeds + 1)
    ]


def test_the_segments_of_killed_processes_are_rebuilt_from_their_metrics_rows():
    # Chunks of 2 updates: a process killed after update 4 (its clock at 10 s, then 12 s), one
    # resumed from there and killed after update 8 (its own clock from 0 again), then one
    # killed after its only chunk.
    clock = {1: 10.0, 2: 10.0, 3: 12.0, 4: 12.0, 5: 9.0, 6: 9.0, 7: 13.0, 8: 13.0, 9: 8.0, 10: 8.0}
    assert recovered_segments(rows(clock), steps_per_update=100) == [
        {"first_update": 1, "last_update": 4, "wall_seconds": 12.0, "env_steps_per_second": 100.0,
         "recovered": "metrics.csv"},
        {"first_update": 5, "last_update": 8, "wall_seconds": 13.0, "env_steps_per_second": 50.0,
         "recovered": "metrics.csv"},
        {"first_update": 9, "last_update": 10, "wall_seconds": 8.0, "env_steps_per_second": 25.0,
         "recovered": "metrics.csv"},
    ]  # fmt: skip
    # After the segments a summary records, before the latest process's own.
    this = {"first_update": 9, "last_update": 12}
    recorded = {"segments": [{"first_update": 1, "last_update": 4}]}
    assert run_segments(recorded, rows(clock), this, 100) == [
        {"first_update": 1, "last_update": 4},
        {"first_update": 5, "last_update": 8, "wall_seconds": 13.0, "env_steps_per_second": 50.0,
         "recovered": "metrics.csv"},
        this,
    ]  # fmt: skip
    assert run_segments(None, rows({1: 4.0}), {"first_update": 2}, 10) == [
        {"first_update": 1, "last_update": 1, "wall_seconds": 4.0, "env_steps_per_second": 2.5,
         "recovered": "metrics.csv"},
        {"first_update": 2},
    ]  # fmt: skip
    assert recovered_segments(rows({1: math.nan}), 100) == recovered_segments([], 100) == []


def test_a_resume_after_a_process_left_no_summary_counts_its_time(copy_of_run, tiny_config):
    """As after SIGKILL: the process that trained updates 1-2 wrote checkpoint 2 and its rows, then
    no summary.json."""
    (copy_of_run / "summary.json").unlink()
    clock = {int(r["update"]): r["wall_seconds"] for r in read_metrics(copy_of_run)}
    _, summary = train(tiny_config, copy_of_run, resume=True, from_update=2, progress=False, log=lambda _: None)
    first, second = summary["segments"]
    assert (first["first_update"], first["last_update"], first["recovered"]) == (1, 2, "metrics.csv")
    assert first["wall_seconds"] == clock[2]
    assert (second["first_update"], second["last_update"]) == (3, 4)
    assert summary["wall_seconds"] == pytest.approx(first["wall_seconds"] + second["wall_seconds"])


@pytest.fixture
def copy_of_run(resumed_run, tmp_path):
    run_dir = tmp_path / "copy"
    shutil.copytree(resumed_run[0], run_dir)
    return run_dir


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--env", "hopper"], "cannot resume .* with env='Hopper-v5': the run was trained with env='brax-inverted_p"),
        (["--policy", "mlp"], "with policy='mlp'"),
        (["--seeds", "3"], "with seeds=3"),
        (["--set", "lstm_hidden_size=16"], "with lstm_hidden_size=16"),
    ],
)
def test_resume_with_a_contradicting_config_is_refused(copy_of_run, extra, message, capsys):
    before = snapshot(copy_of_run)
    assert re.search(message, error_line(train_main, ["--resume", str(copy_of_run), *extra], capsys))
    assert snapshot(copy_of_run) == before


def test_resume_of_something_that_is_not_a_run(tmp_path, capsys):
    assert "is not a pi_jax run directory" in error_line(train_main, ["--resume", str(tmp_path)], capsys)


def test_resume_without_checkpoints(copy_of_run, capsys):
    shutil.rmtree(copy_of_run / "checkpoints")
    before = snapshot(copy_of_run)
    assert "no checkpoint in" in error_line(train_main, ["--resume", str(copy_of_run)], capsys)
    assert snapshot(copy_of_run) == before


def damage_checkpoint(run_dir: pathlib.Path, update: int, damage: str) -> None:
    """Truncates the biggest file of a checkpoint's train_state, or deletes that item."""
    step_dir = run_dir / "checkpoints" / str(update) / "train_state"
    files = sorted(p for p in step_dir.rglob("*") if p.is_file() and p.stat().st_size > 0)
    biggest = max(files, key=lambda p: p.stat().st_size)
    if damage == "truncate":
        biggest.write_bytes(biggest.read_bytes()[: biggest.stat().st_size // 2])
    else:
        shutil.rmtree(step_dir)


@pytest.mark.parametrize("damage", ["truncate", "delete"])
def test_damaged_checkpoint_is_refused_naming_the_newest_readable_one(copy_of_run, damage, capsys):
    damage_checkpoint(copy_of_run, 4, damage)
    before = snapshot(copy_of_run)
    err = error_line(train_main, ["--resume", str(copy_of_run), "--no-progress"], capsys)
    assert "checkpoints/4 cannot be read" in err
    assert (
        f"the newest readable checkpoint is update 2: continue from it with --resume {copy_of_run} --from-update 2"
        in err
    )
    assert snapshot(copy_of_run) == before


def test_resume_from_an_older_checkpoint_past_a_damaged_one(copy_of_run, tiny_run, capfd):
    """Through train.py's watcher: its training process (a child, hence capfd) gets --from-update."""
    damage_checkpoint(copy_of_run, 4, "truncate")
    assert train_main(["--resume", str(copy_of_run), "--from-update", "2", "--no-progress"]) == 0
    assert "moved the checkpoints of updates 4" in capfd.readouterr().out
    # The same run as in one go: metrics cut back to update 2, then trained again.
    one_go_dir, _, one_go_summary = tiny_run
    assert without_wall_seconds(copy_of_run / "metrics.csv") == without_wall_seconds(one_go_dir / "metrics.csv")
    summary = json.loads((copy_of_run / "summary.json").read_text())
    assert summary["status"] == "completed" and summary["latest_checkpoint"] == 4
    assert [(s["first_update"], s["last_update"]) for s in summary["segments"]] == [(1, 2), (3, 4), (3, 4)]
    for seed, metrics in one_go_summary["per_seed"].items():  # rows after update 2 counted once
        assert summary["per_seed"][seed]["average_reward"] == pytest.approx(metrics["average_reward"], rel=1e-12)
    # The damaged checkpoint is kept aside, not deleted; the new one reads back.
    assert (copy_of_run / "discarded_checkpoints" / "4" / "train_state").is_dir()
    assert pi_jax.load_policy(copy_of_run).step == 4


def test_from_update_needs_resume_and_a_saved_update(copy_of_run, capsys):
    assert "--from-update N needs --resume RUN_DIR" in error_line(train_main, ["--from-update", "2"], capsys)
    assert "no checkpoint for update 3" in error_line(
        train_main, ["--resume", str(copy_of_run), "--from-update", "3"], capsys
    )


def test_nan_stops_training_and_keeps_the_last_good_checkpoint(tiny_config, tmp_path, capsys):
    run_dir = tmp_path / "run"
    train(tiny_config, run_dir, progress=False, tensorboard=False, stop_after_updates=2)
    good = snapshot(run_dir / "checkpoints")
    # Resumed with an absurd learning rate, the parameters overflow in the next chunk.
    _, summary = train(tiny_config.replace(learning_rate=1e38), run_dir, resume=True, progress=False, tensorboard=False)
    assert summary["status"] == "diverged"
    assert summary["updates"] == 2 and summary["latest_checkpoint"] == 2
    assert "The last good checkpoint is update 2" in capsys.readouterr().out
    assert snapshot(run_dir / "checkpoints") == good
    assert pi_jax.load_policy(run_dir).step == 2


@pytest.mark.parametrize("signum", ["SIGTERM", "SIGUSR2"])
def test_a_stop_signal_to_the_whole_process_group_saves_and_the_cli_resumes(tmp_path, signum):
    """As Ctrl-C, `kill` or SLURM's time-limit warning (USR2 to every process of the job step)
    do: the run and its stderr filter process both get the signal; the run saves and says so."""
    import os
    import signal
    import subprocess
    import sys
    import time

    root = pathlib.Path(__file__).resolve().parent.parent
    run_dir = tmp_path / "run"
    cmd = [
        sys.executable,
        "train.py",
        "--config",
        "tiny",
        "--run-dir",
        str(run_dir),
        "--no-progress",
        "--set",
        "total_steps=64000",
    ]
    proc = subprocess.Popen(
        cmd,
        cwd=root,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env={**os.environ},
        start_new_session=True,
    )
    metrics = run_dir / "metrics.csv"
    deadline = time.time() + 300
    while time.time() < deadline and (not metrics.exists() or len(metrics.read_text().splitlines()) < 3):
        assert proc.poll() is None, proc.stdout.read()
        time.sleep(0.5)
    os.killpg(proc.pid, getattr(signal, signum))
    out, _ = proc.communicate(timeout=300)
    assert proc.returncode == 0, out
    assert f"{signum} received" in out and f"Resume with: python train.py --resume {run_dir}" in out
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["status"] == "interrupted"
    stopped_at = summary["latest_checkpoint"]
    assert 0 < stopped_at < 1000 and summary["updates"] == stopped_at
    rows = metrics.read_text().splitlines()[1:]
    assert len(rows) == 2 * stopped_at  # two seeds

    # Resume, shortening the run so that it ends soon after the checkpoint.
    steps = (stopped_at + 2) * 64
    done = subprocess.run(
        [sys.executable, "train.py", "--resume", str(run_dir), "--steps", str(steps), "--no-progress"],
        cwd=root,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["status"] == "completed" and summary["updates"] == stopped_at + 2
    updates = [int(line.split(",")[0]) for line in metrics.read_text().splitlines()[1:]]
    assert updates == [u for u in range(1, stopped_at + 3) for _ in range(2)]
