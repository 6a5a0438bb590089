"""The seven MJX tasks step as Gymnasium's v5 tasks: one step from the states Gymnasium visits
gives what `gymnasium.make(...)` gives (test_gymnasium_tasks.py: resets, spaces, transfer).

Tolerances, from measured float32 error (docs/gymnasium-tasks.md has the table): MJX runs in
float32 with the trainer's solver setting (`max_ls_iterations` 8), Gymnasium in float64. The
largest one-step differences over 300 transitions per task were 4e-4 in qvel, 2e-5 in
reward and, relative to the value, 2e-3 in an observation (Humanoid's actuator and contact
forces, which reach thousands). A transition is "close" when every quantity is within
`ATOL + RTOL * |Gymnasium's value|`. Two tasks have transitions that are not, contact events at
the activation boundary: an Ant foot within float32 rounding of the contact margin touches in
one computation and not in the other (2-7% of its random-action transitions over seeds 0-3;
the worst moved qvel by 0.3), and a Humanoid contact force differs by 0.04-0.2 where the
solvers (Gymnasium's PGS, MJX's Newton) split a contact's force differently (0-0.3%). The test
allows Ant 10% and Humanoid 2% of them, every other task none.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import trained_env

from pi_jax.config import GYMNASIUM_TASKS
from pi_jax.tasks import gymnasium_check

pytestmark = pytest.mark.slow  # one MJX program per task

ATOL, RTOL = 1e-3, 1e-3
NOT_CLOSE_ALLOWED = {"Ant-v5": 0.10, "Humanoid-v5": 0.02}
TERMINATING = {"Hopper-v5", "Walker2d-v5", "Ant-v5", "Humanoid-v5"}


@pytest.mark.parametrize("task_id", GYMNASIUM_TASKS)
def test_one_step_from_gymnasiums_own_states_matches_gymnasium(task_id):
    transitions = gymnasium_check.visited_transitions(task_id, steps=300, seed=1)
    if task_id in TERMINATING:  # random actions fall over: the states include falls and contact
        assert transitions.terminated.any()
    out = gymnasium_check.mjx_one_steps(trained_env(task_id).brax_env, transitions)
    np.testing.assert_array_equal(out["terminated"], transitions.terminated)
    reference = {
        "obs": transitions.next_obs,
        "reward": transitions.reward,
        "qpos": transitions.next_qpos,
        "qvel": transitions.next_qvel,
    }
    close = np.ones(len(transitions.reward), bool)
    for name, expected in reference.items():
        expected = np.asarray(expected, np.float64).reshape(len(close), -1)
        got = np.asarray(out[name], np.float64).reshape(len(close), -1)
        close &= np.all(np.abs(got - expected) <= ATOL + RTOL * np.abs(expected), axis=1)
    assert 1 - close.mean() <= NOT_CLOSE_ALLOWED.get(task_id, 0.0), f"{(~close).sum()} transitions differ"
