"""Importing pi_jax changes nothing in the process; `pi_jax.setup()` is what the commands call."""

import json
import os
import pathlib
import subprocess
import sys

import pytest

import pi_jax

PACKAGE = pathlib.Path(pi_jax.__file__).resolve().parent

PROCESS_STATE = """
import json, os, sys
def state():
    children = []
    for task in os.listdir("/proc/self/task"):
        with open(f"/proc/self/task/{task}/children") as f:
            children += f.read().split()
    return {"environ": dict(os.environ), "fd2": os.readlink("/proc/self/fd/2"), "children": sorted(children)}
"""


def library_modules() -> list[str]:
    """Every module of the package, by its import name."""
    names = []
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
        names.append(".".join(parts[:-1] if parts[-1] == "__init__" else parts))
    return names


def run_python(code: str, tmp_path: pathlib.Path) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("XLA_FLAGS", "MUJOCO_GL", "PI_JAX_STDERR_FILTER")}
    env.pop("DISPLAY", None)
    with open(tmp_path / "stderr", "w") as stderr:  # a file: fd 2 is something readlink names
        done = subprocess.run(
            [sys.executable, "-c", PROCESS_STATE + code], env=env, stdout=subprocess.PIPE, stderr=stderr, text=True
        )
    assert done.returncode == 0, (tmp_path / "stderr").read_text()[-3000:]
    return json.loads(done.stdout.splitlines()[-1])


def test_every_module_of_the_package_is_found():
    modules = library_modules()
    assert {"pi_jax", "pi_jax.train", "pi_jax.tasks.c_physics", "pi_jax.console.stderr_filter"} <= set(modules)


@pytest.mark.slow
def test_importing_every_module_leaves_the_environment_fd_2_and_the_children_as_they_were(tmp_path):
    code = (
        "before = state()\n"
        f"import importlib\nfor name in {library_modules()!r}:\n    importlib.import_module(name)\n"
        "after = state()\n"
        "print(json.dumps({'before': before, 'after': after, 'imported': sorted(sys.modules)}))\n"
    )
    seen = run_python(code, tmp_path)
    assert {"jax", "mujoco", "brax", "orbax.checkpoint"} <= set(seen["imported"])  # the heavy ones, really imported
    changed = {
        k
        for k in seen["before"]["environ"].keys() | seen["after"]["environ"].keys()
        if seen["before"]["environ"].get(k) != seen["after"]["environ"].get(k)
    }
    assert changed == set(), changed
    assert seen["after"]["fd2"] == seen["before"]["fd2"]
    assert seen["after"]["children"] == seen["before"]["children"] == []


@pytest.mark.slow
def test_setup_gives_one_device_per_core_egl_and_the_stderr_filter(tmp_path):
    code = (
        "import pi_jax\nbefore = state()\npi_jax.setup()\npi_jax.setup()\nafter = state()\n"
        "import jax\n"
        "print(json.dumps({'before': before, 'after': after, 'devices': jax.local_device_count()}))\n"
    )
    seen = run_python(code, tmp_path)
    assert seen["devices"] == pi_jax.usable_cores()
    assert seen["after"]["environ"]["XLA_FLAGS"] == pi_jax.xla_flags("", pi_jax.usable_cores())
    assert seen["after"]["environ"]["MUJOCO_GL"] == "egl"
    assert seen["after"]["fd2"].startswith("pipe:") and not seen["before"]["fd2"].startswith("pipe:")
    assert len(seen["after"]["children"]) == 1  # one filter, though setup ran twice


def test_xla_flags_keep_what_the_user_set():
    assert pi_jax.xla_flags("", 3) == (
        "--xla_cpu_enable_concurrency_optimized_scheduler=false --xla_force_host_platform_device_count=3"
    )
    mine = "--xla_force_host_platform_device_count=1"
    assert pi_jax.xla_flags(mine, 8) == f"{mine} --xla_cpu_enable_concurrency_optimized_scheduler=false"
    assert pi_jax.xla_flags(pi_jax.xla_flags("", 2), 2) == pi_jax.xla_flags("", 2)
