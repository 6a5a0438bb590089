"""A task of the user's own, a Gymnasium-style MuJoCo XML with a reward in JAX, trains with the
same train.py: the module that registers it is named on the command line (`module:name`)."""

import csv
import importlib
import math
import os
import subprocess
import sys
import textwrap

import pytest
import yaml
from conftest import ROOT, error_line

from pi_jax.train import main

USER_MODULE = textwrap.dedent(
    '''
    """A cart on a rail that should stand at x = 0.5: the few lines a task of one's own takes."""
    import jax.numpy as jnp
    import mujoco

    import pi_jax.tasks

    XML = """
    <mujoco>
      <option timestep="0.02"/>
      <worldbody>
        <body name="cart">
          <joint name="rail" type="slide" axis="1 0 0" range="-1 1" damping="0.5"/>
          <geom type="sphere" size="0.1" mass="1"/>
        </body>
      </worldbody>
      <actuator><motor joint="rail" gear="5" ctrlrange="-1 1"/></actuator>
    </mujoco>
    """


    class Rail(pi_jax.tasks.MujocoTask):
        time_limit = 20
        reset_noise_scale = 0.1

        def __init__(self):
            super().__init__(mujoco.MjModel.from_xml_string(XML), frame_skip=2)

        def reward_terms(self, before, after, action):
            return {"reward_near": -jnp.abs(after.qpos[0] - 0.5), "reward_ctrl": -1e-3 * jnp.sum(action**2)}


    pi_jax.tasks.register("Rail-v0", Rail)
    '''
)


def test_an_unimportable_task_module_is_a_one_line_error(capsys):
    message = error_line(main, ["--env", "no_such_module:Rail-v0"], capsys)
    assert "env 'no_such_module:Rail-v0': cannot import 'no_such_module'" in message


@pytest.mark.slow
def test_a_registered_mujoco_task_trains_with_train_py(tmp_path):
    """As the README's line runs it: `python <checkout>/train.py --env my_tasks:...` from the folder
    that holds my_tasks.py (Python puts train.py's folder on sys.path, not the working one)."""
    (tmp_path / "my_tasks.py").write_text(USER_MODULE)
    run_dir = tmp_path / "run"
    command = [sys.executable, str(ROOT / "train.py"), "--config", "tiny", "--env", "my_tasks:Rail-v0"]
    proc = subprocess.run(
        [*command, "--run-dir", str(run_dir), "--no-progress"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=600,
        env={key: value for key, value in os.environ.items() if key != "PYTHONPATH"},
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert yaml.safe_load((run_dir / "config.yaml").read_text())["env"] == "my_tasks:Rail-v0"
    with open(run_dir / "metrics.csv", newline="") as f:
        rows = [r for r in csv.DictReader(f) if r["episodes"] != "0"]
    assert rows and {float(r["episode_length"]) for r in rows} == {20.0}  # the task's own time limit
    assert all(-20 * 1.6 <= float(r["episode_return"]) <= 0 for r in rows)  # |x - 0.5| <= 1.5 per step


def test_an_actuator_without_a_ctrlrange_is_not_clipped(tmp_path, monkeypatch):
    """A MuJoCo task's action range is its actuators' ctrlrange; one without a range is left
    unclipped (MuJoCo's ctrlrange is then 0 0, which would clip every action to 0)."""
    free = USER_MODULE.replace('gear="5" ctrlrange="-1 1"', 'gear="5"').replace('"Rail-v0"', '"FreeRail-v0"')
    (tmp_path / "my_free_tasks.py").write_text(free)
    monkeypatch.syspath_prepend(str(tmp_path))
    importlib.import_module("my_free_tasks")  # registers FreeRail-v0
    from pi_jax.tasks.envs import Env

    env = Env("FreeRail-v0")
    assert list(env.action_low) == [-math.inf] and list(env.action_high) == [math.inf]
