"""The default MJX solver setting reproduces C MuJoCo on hopper; a starved one does not."""

import pytest

from pi_jax.config import Config
from pi_jax.tasks.physics_check import compare

pytestmark = pytest.mark.slow  # compiles MJX steps


def test_default_line_search_matches_c_mujoco_and_one_iteration_does_not():
    default = Config().max_ls_iterations
    # 400 env steps of random actions: the hopper falls and is in floor contact most of the time.
    faithful, starved = compare("brax-hopper", [default, 1], steps=400)
    # float32 MJX against float64 C MuJoCo, one env step (4 substeps) from the same state.
    assert faithful.one_step_qpos < 1e-5, faithful
    assert faithful.one_step_qvel < 1e-4, faithful
    assert faithful.drift_qpos < 1e-2, faithful
    # One line-search iteration is visibly different physics: the check can tell.
    assert starved.one_step_qvel > 100 * faithful.one_step_qvel, starved
