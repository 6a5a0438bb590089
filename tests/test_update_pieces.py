"""Worked examples of the update's host-free pieces: reward scaling, the recent-returns ring
buffer, and the metrics a resumed run keeps."""

import math

import jax.numpy as jnp
import numpy as np
import pytest
from brax.training.acme import running_statistics, specs

from pi_jax import config as config_lib
from pi_jax.learners.onpolicy.rollout import Trajectory
from pi_jax.learners.onpolicy.trainer import RECENT_EPISODES
from pi_jax.learners.ppo.trainer import PPOTrainer
from pi_jax.run.directory import CSV_HEADER, keep_metrics_until
from pi_jax.run.metrics import LearningCurves
from pi_jax.tasks.envs import Env


@pytest.fixture(scope="module")
def trainer():
    config = config_lib.load("tiny").replace(gamma=0.5, normalize_rewards=True, reward_scale=1.0)
    return PPOTrainer(config, Env.from_config(config))


def trajectory(rewards, terminations, truncations=None, episode_returns=None) -> Trajectory:
    """A [T, N] trajectory with only the fields the pieces below read."""
    rewards = jnp.asarray(rewards, jnp.float32)
    zeros = jnp.zeros(rewards.shape)
    flags = jnp.zeros(rewards.shape, bool)
    return Trajectory(
        obs=zeros[..., None],
        starts=flags,
        actions=zeros[..., None],
        log_probs=zeros,
        rewards=rewards,
        terminations=jnp.asarray(terminations, bool),
        truncations=flags if truncations is None else jnp.asarray(truncations, bool),
        final_obs=zeros[..., None],
        episode_returns=zeros if episode_returns is None else jnp.asarray(episode_returns, jnp.float32),
        episode_lengths=zeros,
    )


class Stats:
    """The two fields of TrainState that `scale_rewards` reads."""

    def __init__(self, discounted_return):
        self.return_stats = running_statistics.init_state(specs.Array((), jnp.float32))
        self.discounted_return = jnp.asarray(discounted_return, jnp.float32)


def test_rewards_are_divided_by_the_running_std_of_the_discounted_return(trainer):
    # gamma 0.5; one env; the episode ends at t = 1 (terminated), so the return restarts at t = 2:
    # discounted returns 1, 0.5 * 1 + 2 = 2.5, then 3; mean 13/6, std (population) sqrt(13/18)
    traj = trajectory([[1.0], [2.0], [3.0]], [[False], [True], [False]])
    rewards, stats, discounted = trainer.scale_rewards(Stats([0.0]), traj)
    std = math.sqrt(13 / 18)
    np.testing.assert_allclose(rewards[:, 0], np.array([1.0, 2.0, 3.0]) / std, rtol=1e-5)
    assert float(stats.mean) == pytest.approx(13 / 6) and float(stats.std) == pytest.approx(std, rel=1e-5)
    np.testing.assert_allclose(discounted, [3.0])  # carried into the next rollout


def test_scaled_rewards_are_clipped_to_10(trainer):
    # 200 one-step episodes, one of reward 1: the returns' std is sqrt(p (1 - p)), p = 1/200,
    # about 0.0705, so that reward scales to 14.2 and is clipped to 10
    rewards = np.zeros((200, 1))
    rewards[-1] = 1.0
    scaled, stats, _ = trainer.scale_rewards(Stats([0.0]), trajectory(rewards, np.ones((200, 1), bool)))
    assert float(stats.std) == pytest.approx(math.sqrt(1 / 200 * (1 - 1 / 200)), rel=1e-4)
    assert float(scaled[-1, 0]) == 10.0 and not np.asarray(scaled[:-1]).any()


class Finished:
    """The two fields of TrainState that `record_episodes` reads."""

    def __init__(self, recent, finished):
        self.recent_returns = jnp.asarray(recent, jnp.float32)
        self.episodes_finished = jnp.asarray(finished, jnp.int32)


def test_the_recent_returns_ring_buffer_wraps(trainer):
    assert RECENT_EPISODES == 10
    # 8 episodes finished before; 4 more end in this rollout: they take slots 8, 9, 0 and 1,
    # in time order (t, then env)
    dones = [[True, False], [False, True], [True, True]]
    returns = [[11.0, 0.0], [0.0, 12.0], [13.0, 14.0]]
    traj = trajectory(np.zeros((3, 2)), dones, episode_returns=returns)
    recent, finished = trainer.record_episodes(Finished(np.arange(10.0), 8), traj)
    np.testing.assert_array_equal(recent, [13, 14, 2, 3, 4, 5, 6, 7, 11, 12])
    assert int(finished) == 12


def test_truncations_count_as_finished_episodes(trainer):
    traj = trajectory([[0.0]], [[False]], truncations=[[True]], episode_returns=[[5.0]])
    recent, finished = trainer.record_episodes(Finished(np.zeros(10), 0), traj)
    assert float(recent[0]) == 5.0 and int(finished) == 1


def test_a_resumed_run_keeps_the_metrics_up_to_its_checkpoint(tmp_path):
    """Rows written after the checkpoint (a crash can leave the last one half-written) go."""
    columns = CSV_HEADER.strip().split(",")
    rows = []
    for update in (1, 2, 3):
        for seed in (1, 2):
            values = {name: "" for name in columns}
            values.update(
                update=update,
                env_steps=64 * update,
                seed=seed,
                episode_return=10 * update + seed,
                episodes=1,
                wall_seconds=1.5,
            )
            rows.append(",".join(str(values[name]) for name in columns))
    path = tmp_path / "metrics.csv"
    path.write_text(CSV_HEADER + "\n".join(rows) + "\n1")  # a torn last row: the "1" of update 12's, say
    keep_metrics_until(path, 2)
    lines = path.read_text().splitlines()
    assert lines[0] == CSV_HEADER.strip() and [line.split(",")[:3] for line in lines[1:]] == [
        ["1", "64", "1"],
        ["1", "64", "2"],
        ["2", "128", "1"],
        ["2", "128", "2"],
    ]
    curves = LearningCurves.from_metrics_file(tmp_path, seeds=[1, 2], last_update=1)
    np.testing.assert_array_equal(curves.average(), [11.0, 12.0])  # update 2's rows not counted
    curves = LearningCurves.from_metrics_file(tmp_path, seeds=[1, 2], last_update=2)
    np.testing.assert_array_equal(curves.average(), [16.0, 17.0])
    np.testing.assert_array_equal(curves.latest, [21.0, 22.0])


def test_a_run_written_before_a_column_existed_resumes_with_that_column_empty(tmp_path):
    """A run directory from before the diagnostics columns: its rows keep their values under
    today's header, the new columns empty (NaN when read)."""
    from pi_jax.run.directory import CSV_COLUMNS, DIAGNOSTIC_COLUMNS, read_metrics

    old = [name for name in CSV_COLUMNS if name not in DIAGNOSTIC_COLUMNS]
    row = {name: str(i) for i, name in enumerate(old)} | {"update": "1", "seed": "1"}
    path = tmp_path / "metrics.csv"
    path.write_text(",".join(old) + "\n" + ",".join(row[name] for name in old) + "\n")
    keep_metrics_until(path, 1)
    assert path.read_text().splitlines()[0] == CSV_HEADER.strip()
    (back,) = read_metrics(tmp_path)
    assert all(back[name] == float(row[name]) for name in old)
    assert all(math.isnan(back[name]) for name in DIAGNOSTIC_COLUMNS)
