"""What a policy's networks see on Ant-v5, by part of the observation: are the contact forces
spiky inputs once normalised?

    python docs/results/probe-2026-12-21-ant-obs/observation_scale.py RUN_DIR [RUN_DIR ...]

For each seed of each run (its latest checkpoint): how many observation entries the running
normaliser holds at its std floor (constant in every training observation), then the normalised
observation (`normalize_observations`, as in training), over STEPS steps of the
deterministic policy in Gymnasium's Ant-v5 (reset at each episode end, seed 0): the mean |z|, its
RMS, the fraction of entries beyond 3 and at the clip, for the 27 joint positions and velocities
and the 78 contact forces apart. Also each seed's per-dimension std: the KL of a mean shift
sums 1 / std_d^2 over the action dimensions, more than A / mean(std)^2 when the stds differ.
"""

import sys

import gymnasium as gym
import numpy as np

import pi_jax
from pi_jax.learners.acting import OBS_CLIP, normalize_observations
from pi_jax.run.directory import load_run_config

STEPS = 1000
GROUPS = {"qpos, qvel": slice(0, 27), "contact forces": slice(27, None)}
STD_FLOOR = 1.0001e-6
"""Just above brax running_statistics' default std_min_value, 1e-6: a std there saw no variation."""


def normalised_observations(policy, steps: int = STEPS) -> np.ndarray:
    """[steps, obs_size] observations the policy sees while acting in Gymnasium's Ant-v5."""
    env = gym.make("Ant-v5")
    obs, _ = env.reset(seed=0)
    carry, seen = policy.initial_carry(), []
    for _ in range(steps):
        obs = obs.astype(np.float32)
        seen.append(np.asarray(normalize_observations(obs, policy.obs_stats)))
        action, carry = policy(obs, carry)
        obs, _, terminated, truncated, _ = env.step(np.clip(action, -1.0, 1.0))
        if terminated or truncated:
            obs, _ = env.reset()
            carry = policy.initial_carry()
    return np.array(seen)


def report(run_dir: str, seed: int) -> None:
    policy = pi_jax.load_policy(run_dir, seed=seed)
    std = np.asarray(policy.obs_stats.std)
    z = normalised_observations(policy)
    print(f"{run_dir} seed {seed} (update {policy.step}):")
    for name, part in GROUPS.items():
        zs = z[:, part]
        print(
            f"  {name:15s} entries {zs.shape[1]:3d}, at the std floor {int((std[part] <= STD_FLOOR).sum()):2d}; "
            f"mean |z| {np.abs(zs).mean():.3f}, RMS {np.sqrt((zs**2).mean()):.3f}, "
            f"beyond 3: {(np.abs(zs) > 3).mean():.2%}, at the clip: {(np.abs(zs) >= OBS_CLIP).mean():.2%}"
        )
    log_std = np.asarray(policy.params["log_std"])
    ratio = np.mean(np.exp(-2 * log_std)) / np.exp(-2 * log_std.mean())
    dims = " ".join(f"{value:.2f}" for value in log_std)
    print(f"  log_std per action dim: {dims}; mean of 1/std^2 over them / 1/exp(mean log_std)^2 = {ratio:.2f}")


if __name__ == "__main__":
    for run in sys.argv[1:]:
        for seed in load_run_config(run).seed_numbers:
            report(run, seed)
