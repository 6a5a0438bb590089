"""Shared fixtures. MJX programs compile slowly on a CPU, so tests share a few runs
and a persistent XLA compilation cache (subprocess runs of the same config hit it)."""

import os
import pathlib
import shutil
import subprocess
import sys
import tempfile

os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", str(pathlib.Path(tempfile.gettempdir()) / "pi_jax_test_xla_cache"))
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0")
# The C++ LSTM kernel wherever it builds, in this process and every subprocess: the suite would
# otherwise time the kernel against XLA's loops once per LSTM size it meets (tests/test_lstm_path.py
# tests that timing; tests/test_lstm_kernel.py and test_networks.py check the two paths agree).
os.environ.setdefault("PI_JAX_LSTM_KERNEL", "kernel")

import pi_jax  # noqa: E402

pi_jax.setup()  # this process as the commands set theirs up: one CPU device per core, EGL, the stderr filter

import jax  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from pi_jax import config as config_lib  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parent.parent


SLOWEST_FILES = (
    "test_gymnasium_steps.py",
    "test_acktr.py",
    "test_sweep_stops.py",
    "test_trainer.py",
    "test_resume.py",
    "test_sweep_slurm.py",
    "test_sweep.py",
    "test_bench.py",
    "test_report_and_notebook.py",
    "test_load_policy.py",
    "test_cli.py",
    "test_physics_check.py",
    "test_gymnasium_tasks.py",
)
"""The test files that take longest (`make test` prints the slowest tests), slowest first."""


def pytest_collection_modifyitems(items):
    """Runs the slowest files first. `make test` runs the suite on two processes (pytest-xdist,
    `-n 2 --dist loadfile`), which hand out whole files in this order; slowest first, the two
    finish together instead of one waiting on a long file dealt out last."""
    rank = {name: i for i, name in enumerate(SLOWEST_FILES)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))  # stable: the rest as collected


def trained_env(task_id: str, physics: str = "mjx"):
    """The task as the paper preset trains on it (its solver setting included), on `physics`."""
    from pi_jax.tasks.envs import Env

    return Env.from_config(config_lib.load("paper").replace(env=task_id, physics=physics))


def run_sweep(*args, env=None, timeout=900) -> subprocess.CompletedProcess:
    """`python -m pi_jax.sweep ARGS` from the repository's root, its output captured."""
    command = [sys.executable, "-m", "pi_jax.sweep", *map(str, args)]
    return subprocess.run(command, cwd=ROOT, env=env, capture_output=True, text=True, timeout=timeout)


def write_sweep(path: pathlib.Path, **spec) -> pathlib.Path:
    """A sweep file at `path` holding `spec`."""
    import yaml

    path.write_text(yaml.safe_dump(spec, sort_keys=False))
    return path


def metric_rows(run_dir: pathlib.Path) -> list[tuple]:
    """metrics.csv without its wall-clock column, as text (so equal means bitwise equal)."""
    import csv

    with open(run_dir / "metrics.csv", newline="") as f:
        return [tuple(v for k, v in row.items() if k != "wall_seconds") for row in csv.DictReader(f)]


def error_line(main, argv, capsys) -> str:
    """A command's `main(argv)` must exit with status 2 and one line on stderr; returns that line."""
    with pytest.raises(SystemExit) as info:
        main(argv)
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    return err


def assert_same_bits(tree, other):
    """Every leaf of the two pytrees is equal, bit for bit."""
    leaves, other_leaves = jax.tree.leaves(tree), jax.tree.leaves(other)
    assert len(leaves) == len(other_leaves)
    for a, b in zip(leaves, other_leaves):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


@pytest.fixture(scope="session")
def tiny_config():
    """configs/tiny.yaml: 2 seeds, inverted_pendulum, 4 updates of 4 envs x 16 steps."""
    return config_lib.load("tiny")


@pytest.fixture(scope="session")
def tiny_run(tiny_config, tmp_path_factory):
    """One 2-seed run of the tiny config: (run_dir, final state, summary)."""
    from pi_jax.run.experiment import train

    run_dir = tmp_path_factory.mktemp("tiny_run") / "run"
    state, summary = train(tiny_config, run_dir, progress=False)
    return run_dir, state, summary


@pytest.fixture(scope="session")
def resumed_run(tiny_config, tmp_path_factory):
    """The tiny run stopped after 2 of its 4 updates, then resumed to the end."""
    from pi_jax.run.experiment import train

    run_dir = tmp_path_factory.mktemp("resumed") / "run"
    _, stopped = train(tiny_config, run_dir, progress=False, stop_after_updates=2)
    assert stopped["status"] == "interrupted" and stopped["latest_checkpoint"] == 2
    state, summary = train(tiny_config, run_dir, resume=True, progress=False)
    return run_dir, state, summary


@pytest.fixture
def copy_of_run(resumed_run, tmp_path):
    """A copy of the resumed tiny run that a test may change or damage."""
    run_dir = tmp_path / "copy"
    shutil.copytree(resumed_run[0], run_dir)
    return run_dir
