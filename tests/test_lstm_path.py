"""Which loops a CPU program's LSTM runs (pi_jax.models.lstm_path): the setting, the timing, its cache."""

import json

import jax
import jax.numpy as jnp
import pytest

from pi_jax.config import ConfigError
from pi_jax.models import lstm, lstm_kernel, lstm_path

pytestmark = pytest.mark.slow  # builds the kernel and times both paths


@pytest.fixture
def fresh_choice(monkeypatch, tmp_path):
    """An empty cache directory for the kernel and its timings; the choice is made again after."""
    monkeypatch.setenv("PI_JAX_CACHE_DIR", str(tmp_path))
    lstm_path.forget()
    yield tmp_path
    monkeypatch.undo()
    lstm_path.forget()


def lowers_to_the_kernel(hidden_size: int) -> bool:
    """Whether the gradient of an LSTM layer of `hidden_size` compiles for the CPU with the kernel."""
    weights = lstm.LSTMWeights(
        jnp.ones((3, 4 * hidden_size)), jnp.ones((hidden_size, 4 * hidden_size)), jnp.ones(4 * hidden_size)
    )
    carry = (jnp.zeros((2, hidden_size)), jnp.zeros((2, hidden_size)))

    def loss(weights):
        return lstm.lstm_sequence(weights, carry, jnp.ones((5, 2, 3)), jnp.zeros((5, 2), bool))[1].sum()

    return lstm_kernel.FORWARD_TARGET in jax.jit(jax.grad(loss)).lower(weights).as_text()


def test_a_bad_setting_is_a_clear_error(monkeypatch):
    monkeypatch.setenv("PI_JAX_LSTM_KERNEL", "fast")
    with pytest.raises(ConfigError, match="PI_JAX_LSTM_KERNEL must be 'auto', 'kernel' or 'xla', not 'fast'"):
        lstm_path.check_setting()


@pytest.mark.parametrize("setting, path", [("xla", lstm_path.XLA), ("kernel", lstm_path.KERNEL)])
def test_the_setting_decides_without_timing(setting, path, fresh_choice, monkeypatch):
    monkeypatch.setenv("PI_JAX_LSTM_KERNEL", setting)
    monkeypatch.setattr(lstm_path, "time_both", lambda hidden_size: pytest.fail("timed"))
    assert lstm_path.choice(8) == lstm_path.Choice(path, f"PI_JAX_LSTM_KERNEL={setting}")
    assert lowers_to_the_kernel(8) == (path == lstm_path.KERNEL)
    assert not list(fresh_choice.glob("lstm_path_*.json"))


def test_auto_times_both_paths_once_per_machine_and_size(fresh_choice, monkeypatch):
    """The first choice for a size times both paths (here from inside a trace, where lstm.py
    asks), takes the faster and keeps the timing; later processes read it."""
    monkeypatch.setenv("PI_JAX_LSTM_KERNEL", "auto")
    made = {}

    @jax.jit
    def traced(x):
        made["choice"] = lstm_path.choice(16)
        return x + 1

    traced(jnp.zeros(()))
    first = made["choice"]
    seconds = first.seconds
    assert set(seconds) == {lstm_path.KERNEL, lstm_path.XLA} and all(s > 0 for s in seconds.values())
    assert first.path == min(seconds, key=seconds.get)
    assert first.reason == f"timed on this CPU: kernel {seconds['cpu kernel']:.3f} s, XLA {seconds['xla']:.3f} s"
    timings = fresh_choice / f"lstm_path_{lstm_kernel.build_key()}.json"
    assert json.loads(timings.read_text()) == {"16": seconds}

    lstm_path.forget()  # as a new process would
    monkeypatch.setattr(lstm_path, "time_both", lambda hidden_size: pytest.fail("timed again"))
    assert lstm_path.choice(16) == first


@pytest.mark.parametrize("faster", [lstm_path.KERNEL, lstm_path.XLA])
def test_the_kept_timing_decides_what_programs_run(faster, fresh_choice, monkeypatch):
    monkeypatch.setenv("PI_JAX_LSTM_KERNEL", "auto")
    seconds = {lstm_path.KERNEL: 2.0, lstm_path.XLA: 2.0, faster: 1.0}
    timings = fresh_choice / f"lstm_path_{lstm_kernel.build_key()}.json"
    timings.write_text(json.dumps({"8": seconds}))
    assert lstm_path.choice(8).path == faster
    assert lowers_to_the_kernel(8) == (faster == lstm_path.KERNEL)


def test_off_the_cpu_the_xla_loops_run():
    assert lstm_path.describe(64, "gpu").path == lstm_path.XLA


def test_a_damaged_timing_file_is_timed_again(fresh_choice, monkeypatch):
    monkeypatch.setenv("PI_JAX_LSTM_KERNEL", "auto")
    timings = fresh_choice / f"lstm_path_{lstm_kernel.build_key()}.json"
    timings.write_text(json.dumps({"8": {"cpu kernel": 1.0}, "16": "fast"}))
    measured = {lstm_path.KERNEL: 3.0, lstm_path.XLA: 2.0}
    monkeypatch.setattr(lstm_path, "time_both", lambda hidden_size: measured)
    assert lstm_path.choice(8) == lstm_path.Choice(
        lstm_path.XLA, "timed on this CPU: kernel 3.000 s, XLA 2.000 s", measured
    )
    assert json.loads(timings.read_text())["8"] == measured
    for damaged in ("{not json", "[]"):
        timings.write_text(damaged)
        lstm_path.forget()
        assert lstm_path.choice(8).path == lstm_path.XLA


def test_a_run_resumed_on_the_other_loops_says_so():
    from pi_jax.run.experiment import lstm_path_change

    kernel = lstm_path.Choice(lstm_path.KERNEL, "timed on this CPU: kernel 0.015 s, XLA 0.021 s")
    assert str(kernel) == "cpu kernel (timed on this CPU: kernel 0.015 s, XLA 0.021 s)"
    assert kernel.record() == {
        "lstm_loops": "cpu kernel",
        "lstm_loops_reason": "timed on this CPU: kernel 0.015 s, XLA 0.021 s",
    }
    assert lstm_path_change({"lstm_loops": "cpu kernel"}, kernel) is None
    assert lstm_path_change(None, kernel) is None  # no summary yet (the last process was killed)
    assert lstm_path_change({"status": "interrupted"}, kernel) is None  # no LSTM before
    assert lstm_path_change({"lstm_loops": "xla"}, kernel) == (
        "pi_jax: this run's last process ran the LSTM loops as xla, this one as cpu kernel (timed on this CPU: "
        "kernel 0.015 s, XLA 0.021 s); it continues within float rounding, not bit for bit "
        "(PI_JAX_LSTM_KERNEL=xla runs xla again)"
    )
