"""The package builds into a wheel without a warning, and the wheel holds what pi_jax reads at
run time: every module, the LSTM kernel's C++ source and the data files."""

import pathlib
import subprocess
import sys
import zipfile

import pytest

ROOT = pathlib.Path(__file__).resolve().parent.parent


@pytest.mark.slow  # a subprocess: pip builds the wheel in an isolated environment
def test_the_wheel_builds_quietly_and_holds_the_sources_and_data(tmp_path):
    command = [sys.executable, "-m", "pip", "wheel", "--no-deps", "--wheel-dir", str(tmp_path), str(ROOT)]
    built = subprocess.run(command, capture_output=True, text=True, timeout=600)
    assert built.returncode == 0, built.stderr
    # pip's own notes about this machine's package indexes aside, nothing may warn
    output = [line for line in (built.stdout + built.stderr).splitlines() if "Location 'file:" not in line]
    assert not [line for line in output if "warning" in line.lower()], "\n".join(output)
    (wheel,) = tmp_path.glob("pi_jax-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    tracked = subprocess.run(["git", "ls-files", "pi_jax"], cwd=ROOT, capture_output=True, text=True, check=True)
    expected = set(tracked.stdout.split())
    assert {
        "pi_jax/models/csrc/lstm_cpu.cc",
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
