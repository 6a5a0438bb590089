"""Shared fixtures. MJX programs compile slowly on a CPU, so tests share a few runs
and a persistent XLA compilation cache (subprocess runs of the same config hit it)."""

import os
import pathlib
import tempfile

os.environ.setdefault(
    "JAX_COMPILATION_CACHE_DIR", str(pathlib.Path(tempfile.gettempdir()) / "pi_jax_test_xla_cache")
)
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0")

import pytest  # noqa: E402

from pi_jax import config as config_lib  # noqa: E402


@pytest.fixture(scope="session")
def tiny_config():
    """configs/tiny.yaml: 2 seeds, inverted_pendulum, 4 updates of 4 envs x 16 steps."""
    return config_lib.load("tiny")


@pytest.fixture(scope="session")
def tiny_run(tiny_config, tmp_path_factory):
    """One 2-seed run of the tiny config: (run_dir, final state, summary)."""
    from pi_jax.experiment import train

    run_dir = tmp_path_factory.mktemp("tiny_run") / "run"
    state, summary = train(tiny_config, run_dir, progress=False)
    return run_dir, state, summary
