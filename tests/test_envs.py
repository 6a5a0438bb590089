import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from pi_jax.config import TASKS
from pi_jax.tasks.envs import Env

pytestmark = pytest.mark.slow  # builds and steps MJX tasks


@pytest.mark.parametrize("task", TASKS)
def test_every_task_builds_by_name(task):
    env = Env(task)
    assert env.observation_size > 0 and env.action_size > 0
    assert env.backend == ("generalized" if task == "brax-swimmer" else "mjx")


def test_observation_size_comes_from_a_traced_reset_never_an_eager_one():
    # brax's own observation_size runs reset eagerly: 1.4 s and 8 MB more at every
    # checkpoint of a hopper run. The size must come from shapes alone.
    env = Env("brax-inverted_pendulum")
    traced = []
    reset = env.brax_env.reset
    env.brax_env.reset = lambda key: traced.append(isinstance(key, jax.core.Tracer)) or reset(key)
    assert env.observation_size == env.observation_size == 4  # cart position, angle, 2 velocities
    assert traced == [True]
    assert jax.jit(env.reset)(jax.random.PRNGKey(0)).obs.shape == (4,)


def test_line_search_cap_lowers_but_never_raises_the_task_setting():
    assert Env("brax-hopper").brax_env.sys.opt.ls_iterations == 50  # MuJoCo's default, kept by brax
    assert Env("brax-hopper", max_ls_iterations=8).brax_env.sys.opt.ls_iterations == 8
    assert Env("brax-hopper", max_ls_iterations=100).brax_env.sys.opt.ls_iterations == 50
    assert Env("brax-ant", max_ls_iterations=8).brax_env.sys.opt.ls_iterations == 4  # brax's own
    assert Env("Hopper-v5", max_ls_iterations=8).brax_env.sys.opt.ls_iterations == 8


def test_time_limit_truncates_resets_and_keeps_the_final_observation():
    env = Env("brax-inverted_pendulum", episode_length=3)

    def run(key):
        state = env.reset(key)

        def step(state, _):
            new_state, info = env.step(state, jnp.zeros(env.action_size))
            return new_state, (info, new_state.obs, new_state.steps)

        return state, jax.lax.scan(step, state, None, length=7)[1]

    first, (info, obs, steps) = jax.jit(run)(jax.random.PRNGKey(0))
    # The pendulum starts near upright; with no force it does not fall in 7 steps.
    np.testing.assert_array_equal(info.terminated, np.zeros(7, bool))
    np.testing.assert_array_equal(info.truncated, np.arange(1, 8) % 3 == 0)
    np.testing.assert_array_equal(steps, [1, 2, 0, 1, 2, 0, 1])
    # After a truncation the episode restarts from the reset state; final_obs is the last one.
    np.testing.assert_allclose(obs[2], first.obs, atol=1e-6)
    assert float(jnp.abs(info.final_obs[2] - first.obs).max()) > 1e-6
    np.testing.assert_allclose(info.final_obs[0], obs[0], atol=1e-6)


def test_swimmer_steps_through_brax_fluid_forces():
    # brax 0.14.2's fluid model calls jnp.clip(a_min=...), a TypeError on jax 0.10 without
    # pi_jax.tasks.envs' shim; the swimmer moves through water, so its forces must be finite
    env = Env("brax-swimmer")
    state = jax.jit(env.reset)(jax.random.PRNGKey(0))
    state, info = jax.jit(env.step)(state, jnp.ones(env.action_size))
    assert np.isfinite(np.asarray(state.obs)).all() and np.isfinite(float(info.reward))
    assert float(jnp.abs(state.core.pipeline_state.qd).sum()) > 0


def test_mujoco_warnings_are_python_warnings_and_write_no_file(tmp_path):
    """brax's half_cheetah XML uses `settotalmass`, deprecated in MuJoCo 4.2: its warning comes as
    a MujocoWarning, once, and no MUJOCO_LOG.TXT appears in the working folder (a fresh process,
    so that no earlier load has warned already)."""
    script = (
        "import warnings\n"
        "from pi_jax.tasks.envs import Env\n"
        "from pi_jax.tasks.mujoco_warnings import MujocoWarning\n"
        "with warnings.catch_warnings(record=True) as caught:\n"
        "    warnings.simplefilter('default')\n"
        "    Env('brax-halfcheetah'); Env('brax-halfcheetah')\n"
        "mujoco = [str(w.message) for w in caught if issubclass(w.category, MujocoWarning)]\n"
        "assert len(mujoco) == 1 and 'settotalmass' in mujoco[0], mujoco\n"
    )
    subprocess.run([sys.executable, "-c", script], cwd=tmp_path, check=True, timeout=300)
    assert list(tmp_path.iterdir()) == []
