"""The seven tasks on C MuJoCo (`physics: mujoco`) are Gymnasium's, bit for bit: one env step from
the states Gymnasium itself visits leaves the same state row (qpos, qvel, warm start, time, ctrl),
whole episodes under fixed actions give Gymnasium's returns and lengths, a policy scores what it
scores in Gymnasium, and the state rows in the training state make resume bitwise at any thread
count. The C programs compile in seconds: the physics is one FFI call."""

from __future__ import annotations

import base64
import json
import re
import zlib

import gymnasium
import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from brax.envs.base import State
from conftest import trained_env

from pi_jax import config as config_lib
from pi_jax.config import GYMNASIUM_TASKS, ConfigError
from pi_jax.tasks.c_physics import CData, rows_as_float64, rows_as_uint32
from pi_jax.tasks.envs import Env, EnvState

INTEGRATION = mujoco.mjtState.mjSTATE_INTEGRATION
EPS32 = float(np.finfo(np.float32).eps)


def state_row(model, data) -> np.ndarray:
    row = np.empty(mujoco.mj_stateSize(model, INTEGRATION))
    mujoco.mj_getState(model, data, row, INTEGRATION)
    return row


def c_data(env: Env, model, data) -> CData:
    """The C physics of Gymnasium's `data` as a previous call would have left it."""
    fields = {name: jnp.asarray(getattr(data, name), jnp.float32) for name in env._stepper.field_shapes}
    return CData(rows=jnp.asarray(rows_as_uint32(state_row(model, data))), fields=fields)


def visited(task_id: str, steps: int, seed: int):
    """Gymnasium's own transitions under uniform and bang-bang actions (half each, so fast states,
    contacts and falls at the health boundary are among them): per step the physics it started
    from, the action, and what Gymnasium gave out."""
    env = gymnasium.make(task_id)
    env.action_space.seed(seed)
    model, data = env.unwrapped.model, env.unwrapped.data
    low, high = env.action_space.low, env.action_space.high
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    rows = []
    for step in range(steps):
        start = {name: np.array(getattr(data, name)) for name in ("qpos", "qvel", "xpos", "xipos", "cinert", "cvel")}
        start.update(
            {name: np.array(getattr(data, name)) for name in ("qfrc_actuator", "cfrc_ext", "ctrl")},
            row=state_row(model, data),
        )
        action = env.action_space.sample() if step % 2 else np.where(rng.random(low.shape) < 0.5, low, high)
        obs, reward, terminated, truncated, _ = env.step(action.astype(np.float32))
        rows.append((start, action.astype(np.float32), obs, reward, terminated, state_row(model, data)))
        if terminated or truncated:
            env.reset()
    env.close()
    return rows


@pytest.fixture(scope="module")
def c_envs():
    return {}


def c_env(c_envs, task_id: str) -> Env:
    if task_id not in c_envs:
        c_envs[task_id] = trained_env(task_id, physics="mujoco")
    return c_envs[task_id]


@pytest.mark.parametrize("task_id", GYMNASIUM_TASKS)
def test_one_step_from_gymnasiums_own_states_is_gymnasiums_bit_for_bit(c_envs, task_id):
    env = c_env(c_envs, task_id)
    transitions = visited(task_id, steps=300, seed=2)
    stepper = env._stepper
    before = CData(
        rows=jnp.asarray(np.stack([rows_as_uint32(t[0]["row"]) for t in transitions])),
        fields={
            name: jnp.asarray(np.stack([t[0][name] for t in transitions]), jnp.float32) for name in stepper.field_shapes
        },
    )
    zero = jnp.zeros(len(transitions))
    state = State(before, jnp.zeros((len(transitions), env.observation_size)), zero, zero, {})
    out = jax.jit(jax.vmap(stepper.step))(state, jnp.asarray(np.stack([t[1] for t in transitions])))

    np.testing.assert_array_equal(
        rows_as_float64(np.asarray(out.pipeline_state.rows)), np.stack([t[5] for t in transitions])
    )
    terminated = np.array([t[4] for t in transitions])
    np.testing.assert_array_equal(np.asarray(out.done) > 0.5, terminated)
    if task_id in ("Hopper-v5", "Walker2d-v5", "Ant-v5", "Humanoid-v5"):
        assert terminated.any()  # falls: states at the health boundary are among them
    obs = np.stack([t[2] for t in transitions])
    # each observation is a float32 copy of a float64 field (Reacher's cos, sin and fingertip
    # offset are computed in float32 from such copies)
    assert np.all(np.abs(np.asarray(out.obs, np.float64) - obs) <= 8 * EPS32 * (1 + np.abs(obs)))
    # the reward's forward velocity is a float32 difference of positions over dt
    reward = np.array([t[3] for t in transitions])
    position = np.max([np.abs(t[0]["qpos"][:3]).max() for t in transitions]) + 1
    tolerance = 8 * EPS32 * (position / float(env.brax_env.dt) + np.abs(reward) + 1)
    assert np.all(np.abs(np.asarray(out.reward, np.float64) - reward) <= tolerance)


def episodes_from_gymnasiums_resets(env: Env, task_id: str, actions: np.ndarray, episodes: int):
    """(returns, lengths) of `episodes` episodes on `env` and in Gymnasium, each from the same reset
    state (Gymnasium's, seed i), under the same action sequence `actions` [T, action_size]."""
    gym = gymnasium.make(task_id)
    model, data = gym.unwrapped.model, gym.unwrapped.data

    def ours(start: EnvState):
        def step(carry, action):
            state, total, length, running = carry
            state, info = env.step(state, action)
            total = total + jnp.where(running, info.reward, 0.0)
            length = length + running
            return (state, total, length, running & ~info.done), None

        carry = (start, jnp.zeros(()), jnp.zeros((), jnp.int32), jnp.array(True))
        return jax.lax.scan(step, carry, jnp.asarray(actions))[0][1:3]

    ours = jax.jit(ours)
    results = []
    for episode in range(episodes):
        gym.reset(seed=episode)
        core = env._stepper.task.first_state(c_data(env, model, data))
        start = EnvState(core=core, reset_core=core, steps=jnp.zeros((), jnp.int32))
        our_return, our_length = ours(start)
        total, length = 0.0, 0
        for action in actions:
            _, reward, terminated, truncated, _ = gym.step(action)
            total, length = total + reward, length + 1
            if terminated or truncated:
                break
        results.append((float(our_return), int(our_length), total, length))
    return np.array(results)


@pytest.mark.parametrize("task_id", GYMNASIUM_TASKS)
def test_whole_episodes_under_fixed_actions_give_gymnasiums_returns_and_lengths(c_envs, task_id):
    env = c_env(c_envs, task_id)
    steps = env.episode_length
    phases = np.linspace(0, np.pi, env.action_size)
    actions = np.sin(0.05 * np.arange(steps)[:, None] + phases) * env.action_high  # smooth, full range
    results = episodes_from_gymnasiums_resets(env, task_id, actions.astype(np.float32), episodes=2)
    ours, our_lengths, theirs, their_lengths = results.T
    np.testing.assert_array_equal(our_lengths, their_lengths)
    # float32 rewards summed in float32 over up to 1000 steps
    np.testing.assert_allclose(ours, theirs, rtol=1e-4, atol=1e-3 * steps)


def test_a_policy_scores_on_c_mujoco_what_it_scores_in_gymnasium(c_envs):
    """A deterministic PI policy (initialised, normalisation included) from Gymnasium's own reset
    states: the observations are float32 copies of the same float64 state, so the actions, the
    states and the returns are Gymnasium's."""
    from brax.training.acme import running_statistics, specs

    from pi_jax.evaluation.policy import Policy
    from pi_jax.models.networks import init_policy, make_policy

    env = c_env(c_envs, "Hopper-v5")
    config = config_lib.load("paper").replace(env="Hopper-v5", seeds=1, physics="mujoco")
    module = make_policy(config, env.action_size)
    params = {"policy": init_policy(module, jax.random.PRNGKey(3), env.observation_size)}
    params["log_std"] = jnp.zeros(env.action_size)
    obs_stats = running_statistics.init_state(specs.Array((env.observation_size,), np.float32))
    policy = Policy(config, params, obs_stats)
    gym = gymnasium.make("Hopper-v5")
    model, data = gym.unwrapped.model, gym.unwrapped.data
    step = jax.jit(env.step)
    for episode in range(4):
        obs, _ = gym.reset(seed=episode)
        core = env._stepper.task.first_state(c_data(env, model, data))
        state = EnvState(core=core, reset_core=core, steps=jnp.zeros((), jnp.int32))
        carry = policy.initial_carry()
        our_obs, ours, theirs, done = np.asarray(state.obs), 0.0, 0.0, False
        while not done:
            np.testing.assert_array_equal(our_obs, obs.astype(np.float32))
            action, carry = policy(obs.astype(np.float32), carry)
            state, info = step(state, jnp.asarray(action))
            obs, reward, terminated, truncated, _ = gym.step(action)
            ours, theirs, done = ours + float(info.reward), theirs + reward, terminated or truncated
            assert bool(info.done) == done
            our_obs = np.asarray(info.final_obs)
        assert ours == pytest.approx(theirs, rel=1e-5)


@pytest.fixture(scope="module")
def c_runs(tmp_path_factory):
    """Hopper-v5 on C MuJoCo, tiny sizes: 4 updates in one go on 1 thread, and 2, then 2 resumed,
    on 2 threads. (state, summary, run directory) of each."""
    from pi_jax.run.experiment import train

    root = tmp_path_factory.mktemp("c_runs")
    config = config_lib.load("tiny").replace(env="Hopper-v5", physics="mujoco", total_steps=256)
    quiet = {"progress": False, "log": lambda *_: None}
    one_go = train(config.replace(physics_threads=1), root / "one", **quiet)
    train(config.replace(physics_threads=2), root / "two", stop_after_updates=2, **quiet)
    resumed = train(config.replace(physics_threads=2), root / "two", resume=True, **quiet)
    return (*one_go, root / "one"), (*resumed, root / "two")


@pytest.mark.slow  # trains three short runs
def test_resume_and_thread_count_leave_the_training_bitwise_the_same(c_runs):
    (one_go, summary, _), (resumed, _, _) = c_runs
    assert summary["physics"] == "mujoco"
    for a, b in zip(jax.tree.leaves(one_go), jax.tree.leaves(resumed)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


@pytest.mark.slow
def test_a_c_run_evaluates_and_renders_on_its_own_physics(c_runs, tmp_path):
    """evaluate and render read the physics from the run; the viewer's body poses follow from
    C MuJoCo's kinematics of the recorded qpos (the hopper starts upright, torso at 1.25 m)."""
    from pi_jax.evaluation.episodes import evaluate
    from pi_jax.render import render

    run_dir = c_runs[0][2]
    report = evaluate(run_dir, 2, "all", None, True, None)
    assert report["physics"] == "mujoco" and set(report["branches"]) >= {"all", "lstm"}
    out = tmp_path / "hopper.html"
    result = render(run_dir, out, episodes=1)
    assert result["frames"] == result["episode_lengths"]["pi"][0] > 0
    encoded = re.search(r'var system = "([A-Za-z0-9+/=]{100,})"', out.read_text())
    system = json.loads(zlib.decompress(base64.b64decode(encoded.group(1))))
    assert '"torso"' in json.dumps(system) and len(system["states"]["x"]) == result["frames"]
    first = system["states"]["x"][0]
    assert np.asarray(first["pos"])[0, 2] == pytest.approx(1.25, abs=0.01)  # the torso, upright


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"physics": "bullet"}, "unknown physics 'bullet'; valid: mujoco, mjx (or null: the machine's default)"),
        (
            {"env": "brax-hopper", "physics": "mujoco"},
            "physics 'mujoco' is for MuJoCo tasks; brax-hopper runs on brax's own pipeline (backend: mjx)",
        ),
        (
            {"physics_threads": 0},
            "physics_threads must be a positive integer (or null: the cores shared among the devices), got 0",
        ),
    ],
)
def test_a_physics_the_task_cannot_run_or_a_bad_thread_count_is_one_line(changes, message):
    with pytest.raises(ConfigError) as caught:
        config_lib.load("paper").replace(**changes)
    assert str(caught.value) == message


def test_a_registered_task_that_is_not_a_mujoco_task_cannot_run_on_c_mujoco():
    from brax import envs as brax_envs

    import pi_jax.tasks

    pi_jax.tasks.register("PendulumOfBrax-v0", lambda: brax_envs.get_environment("inverted_pendulum"))
    with pytest.raises(ConfigError, match="physics 'mujoco' is for MuJoCo tasks"):
        Env("PendulumOfBrax-v0", physics="mujoco")
    assert Env("PendulumOfBrax-v0").physics == "brax/mjx"


def test_a_model_the_batch_api_refuses_is_one_line_before_any_compile():
    from pi_jax.tasks.c_physics import CPhysics
    from pi_jax.tasks.mujoco_task import MujocoTask

    class Sleepy(MujocoTask):  # sleeping bodies keep bookkeeping outside the state rows
        def __init__(self):
            xml = (
                '<mujoco><option><flag sleep="enable"/></option>'
                '<worldbody><body><freejoint/><geom size="0.1"/></body></worldbody></mujoco>'
            )
            super().__init__(mujoco.MjModel.from_xml_string(xml), frame_skip=1)

        def reward_terms(self, before, after, action):
            return {"reward": jnp.zeros(())}

    with pytest.raises(ConfigError) as caught:
        CPhysics(Sleepy())
    assert str(caught.value).startswith("physics 'mujoco': the MuJoCo batch API refused the model: sleep")
    with pytest.raises(ConfigError, match="physics_threads must be a positive integer, got 0"):
        CPhysics(Sleepy(), threads=0)


@pytest.mark.slow
def test_gymnasium_replays_the_programs_evaluation_episodes_return_for_return(c_runs):
    """`evaluate --gymnasium` on a C MuJoCo run starts each Gymnasium episode from the program's
    own reset state for it: the same physics, observations and actions, so every seed's mean
    return in Gymnasium is the program's (float32 rewards summed against float64 ones). From
    Gymnasium's own resets the episodes would be other ones. The report names both physics."""
    from pi_jax.evaluate import format_report
    from pi_jax.evaluation.episodes import evaluate
    from pi_jax.evaluation.gymnasium_transfer import PROGRAM_STARTS, evaluate_in_gymnasium

    run_dir = c_runs[0][2]
    report = evaluate(run_dir, 3, "all", None, True, None)
    report["gymnasium"] = evaluate_in_gymnasium(run_dir, 3, report["seeds"], None)
    assert report["gymnasium"]["starts"] == PROGRAM_STARTS
    for seed, ours in report["branches"]["all"]["per_seed"].items():
        theirs = report["gymnasium"]["per_seed"][seed]
        assert theirs["mean"] == pytest.approx(ours["mean"], rel=1e-5)
        assert theirs["std"] == pytest.approx(ours["std"], rel=1e-3, abs=1e-3)
    line = format_report(report)
    assert "on C MuJoCo" in line and "of the return in the program (C MuJoCo)" in line and "MJX" not in line
