"""The package builds into a wheel without a warning, the wheel holds what pi_jax reads at run
time (every module, the C++ sources, the data files, the presets), and, installed from it into a
fresh virtual environment, pi_jax trains and loads a policy from outside the checkout."""

import os
import pathlib
import subprocess
import sys
import sysconfig
import zipfile

import pytest

ROOT = pathlib.Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> tuple[pathlib.Path, str]:
    """(the wheel pip builds from this checkout, pip's output)."""
    out = tmp_path_factory.mktemp("wheel")
    command = [sys.executable, "-m", "pip", "wheel", "--no-deps", "--wheel-dir", str(out), str(ROOT)]
    built = subprocess.run(command, capture_output=True, text=True, timeout=600)
    assert built.returncode == 0, built.stderr
    (path,) = out.glob("pi_jax-*.whl")
    return path, built.stdout + built.stderr


@pytest.mark.slow  # a subprocess: pip builds the wheel in an isolated environment
def test_the_wheel_builds_quietly_and_holds_the_sources_and_data(wheel):
    wheel, output = wheel
    # pip's own notes about this machine's package indexes aside, nothing may warn
    output = [line for line in output.splitlines() if "Location 'file:" not in line]
    assert not [line for line in output if "warning" in line.lower()], "\n".join(output)
    names = set(zipfile.ZipFile(wheel).namelist())
    tracked = subprocess.run(["git", "ls-files", "pi_jax"], cwd=ROOT, capture_output=True, text=True, check=True)
    expected = set(tracked.stdout.split())
    assert {
        "pi_jax/models/csrc/lstm_cpu.cc",
        "pi_jax/tasks/csrc/mujoco_batch.cc",
        "pi_jax/data/paper_table1.csv",
        "pi_jax/data/random_scores.csv",
    } <= expected
    assert expected <= names, sorted(expected - names)
    configs = subprocess.run(["git", "ls-files", "configs"], cwd=ROOT, capture_output=True, text=True, check=True)
    presets = {f"pi_jax/{path}" for path in configs.stdout.split()}
    assert {"pi_jax/configs/paper.yaml", "pi_jax/configs/sweeps/table1.yaml"} <= presets
    assert presets <= names, sorted(presets - names)


def test_the_presets_are_found_inside_an_installed_package_and_beside_a_checkouts(tmp_path):
    from pi_jax.config import CONFIG_DIR, config_dir

    assert CONFIG_DIR == ROOT / "configs"  # this checkout
    installed = tmp_path / "site-packages" / "pi_jax"
    (installed / "configs").mkdir(parents=True)
    (tmp_path / "site-packages" / "configs").mkdir()  # another distribution's top-level folder
    assert config_dir(installed) == installed / "configs"
    checkout = tmp_path / "checkout" / "pi_jax"
    checkout.mkdir(parents=True)
    assert config_dir(checkout) == tmp_path / "checkout" / "configs"


INSTALLED_RUN = """
import sys, numpy as np, pi_jax
policy = pi_jax.load_policy(sys.argv[1])
action, carry = policy(np.zeros(policy.observation_size, np.float32), policy.initial_carry())
print(pi_jax.__file__, action.shape, policy.step)
"""


@pytest.mark.slow  # subprocesses: a virtual environment, pip, a training run
def test_installed_from_the_wheel_pi_jax_trains_on_the_default_preset_and_loads_the_policy(wheel, tmp_path):
    """The wheel is installed without -e into a new virtual environment, which takes its
    dependencies from this one's site-packages (a path, not an install: no network, seconds), and
    everything runs from a directory outside the checkout."""
    venv, outside = tmp_path / "venv", tmp_path / "elsewhere"
    outside.mkdir()
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True, timeout=120)
    python = venv / "bin" / "python"
    own = subprocess.run([python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                         capture_output=True, text=True, check=True).stdout.strip()  # fmt: skip
    (pathlib.Path(own) / "dependencies.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    install = [python, "-m", "pip", "install", "--no-deps", "--no-index", "--quiet", str(wheel[0])]
    subprocess.run(install, check=True, timeout=300, cwd=outside)
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}

    def run(*args: str) -> str:
        done = subprocess.run([python, *args], capture_output=True, text=True, timeout=900, cwd=outside, env=env)
        assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-4000:]
        return done.stdout

    assert "usage: train.py" in run("-m", "pi_jax.train", "--help")
    small = ["--set", "num_envs=4", "--set", "rollout_length=16", "--set", "num_minibatches=2",
             "--set", "num_epochs=1", "--set", "updates_per_chunk=2"]  # fmt: skip
    run("-m", "pi_jax.train", "--policy", "mlp", "--seeds", "1", "--steps", "128", *small, "--run-dir", "run")
    config = (outside / "run" / "config.yaml").read_text()  # the default preset's task and learning rate
    assert "env: Hopper-v5\n" in config and "learning_rate: 0.0003\n" in config, config
    file, shape, step = run("-c", INSTALLED_RUN, "run").split(maxsplit=2)
    assert pathlib.Path(file).is_relative_to(own) and not pathlib.Path(file).is_relative_to(ROOT)
    assert shape == "(3,)" and step.strip() == "2"  # Hopper-v5's three actuators; 128 steps / 64 per update
