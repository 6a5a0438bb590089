"""The training driver: builds the compiled program and runs it chunk by chunk.

Host-side work (progress, files) happens only between compiled chunks of
`config.updates_per_chunk` updates, never per environment step.
"""

from __future__ import annotations

import dataclasses
import math
import pathlib
import resource
import sys
import time
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from pi_jax.config import Config
from pi_jax.envs import Env
from pi_jax.networks import param_count
from pi_jax.ppo.trainer import RECENT_EPISODES, PPOTrainer, TrainState
from pi_jax.run_dir import RunWriter


def seed_keys(num_seeds: int) -> jax.Array:
    """PRNG keys of seeds 1..num_seeds, stacked [S, 2] (seed s uses PRNGKey(s))."""
    return jnp.stack([jax.random.PRNGKey(seed) for seed in range(1, num_seeds + 1)])


@dataclasses.dataclass
class Program:
    """The compiled pieces of one config: `init(keys)` and `chunk(state, num_updates)`."""

    trainer: PPOTrainer
    init: Any
    chunk: Any


def build_program(config: Config) -> Program:
    env = Env(config.env, config.backend, config.episode_length)
    trainer = PPOTrainer(config, env)
    init = jax.jit(jax.vmap(trainer.init))
    chunk = jax.jit(jax.vmap(trainer.run_chunk, in_axes=(0, None)), donate_argnums=0)
    return Program(trainer, init, chunk)


def resolve(config: Config) -> Config:
    """The config as it will actually run (e.g. swimmer's backend)."""
    from pi_jax.envs import resolve_backend

    return config.replace(backend=resolve_backend(config.env, config.backend))


def final_rewards(state: TrainState) -> np.ndarray:
    """[S] mean return of each seed's last RECENT_EPISODES finished episodes (NaN if none)."""
    recent = np.asarray(state.recent_returns)
    finished = np.asarray(state.episodes_finished)
    out = np.full(recent.shape[0], math.nan)
    for s, n in enumerate(finished):
        if n > 0:
            out[s] = recent[s, : min(int(n), RECENT_EPISODES)].mean()
    return out


def peak_memory_mb() -> float:
    """Peak resident memory of this process so far, in MB."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


class Progress:
    """A tqdm bar over env steps (all seeds), with the latest return per seed."""

    def __init__(self, total_steps: int, enabled: bool):
        from tqdm.auto import tqdm

        self.bar = tqdm(
            total=total_steps, unit="step", unit_scale=True, dynamic_ncols=True,
            disable=not enabled, file=sys.stderr, desc="training",
        )

    def update(self, steps: int, latest_returns: np.ndarray) -> None:
        shown = " ".join("-" if math.isnan(r) else f"{r:.0f}" for r in latest_returns)
        self.bar.set_postfix_str(f"return/seed [{shown}]", refresh=False)
        self.bar.update(steps)

    def close(self) -> None:
        self.bar.close()


def train(
    config: Config,
    run_dir: str | pathlib.Path,
    *,
    progress: bool = True,
    tensorboard: bool = True,
    log=print,
) -> tuple[TrainState, dict[str, Any]]:
    """Trains `config.seeds` seeds in one program; writes the run directory.

    Returns the final TrainState (leading seed axis [S]) and the summary dict.
    """
    config = resolve(config)
    start = time.perf_counter()
    program = build_program(config)
    writer = RunWriter(pathlib.Path(run_dir), config, tensorboard=tensorboard)
    log(
        f"pi_jax: {config.env} ({config.backend}) / {config.policy}, {config.seeds} seed(s), "
        f"{config.num_updates} updates of {config.num_envs} envs x {config.rollout_length} steps "
        f"per seed -> {writer.run_dir}"
    )
    try:
        log("compiling the training program (MJX on a CPU takes a minute)...")
        compile_start = time.perf_counter()
        state = program.init(seed_keys(config.seeds))
        chunk = program.chunk.lower(state, jnp.int32(config.updates_per_chunk)).compile()
        compile_seconds = time.perf_counter() - compile_start

        per_seed_curve_sum = np.zeros(config.seeds)
        per_seed_curve_points = np.zeros(config.seeds)
        latest = np.full(config.seeds, math.nan)
        bar = Progress(config.num_updates * config.steps_per_update * config.seeds, progress)
        run_seconds = 0.0
        done_updates = 0
        status = "running"
        try:
            while done_updates < config.num_updates:
                n = min(config.updates_per_chunk, config.num_updates - done_updates)
                chunk_start = time.perf_counter()
                state, metrics = chunk(state, jnp.int32(n))
                metrics = jax.tree.map(lambda x: np.asarray(x)[:, :n], jax.device_get(metrics))
                run_seconds += time.perf_counter() - chunk_start

                writer.append(done_updates + 1, metrics, time.perf_counter() - start)
                has_episodes = metrics["episodes"] > 0
                per_seed_curve_sum += np.where(has_episodes, metrics["episode_return"], 0).sum(1)
                per_seed_curve_points += has_episodes.sum(1)
                for s in range(config.seeds):
                    finished = np.flatnonzero(has_episodes[s])
                    if finished.size:
                        latest[s] = metrics["episode_return"][s, finished[-1]]
                done_updates += n
                bar.update(n * config.steps_per_update * config.seeds, latest)
                if not np.all(np.isfinite(metrics["loss"])):
                    status = "diverged"
                    log(f"pi_jax: the loss became NaN or infinite by update {done_updates}; stopping")
                    break
            else:
                status = "completed"
        except KeyboardInterrupt:
            status = "interrupted"
            log(f"pi_jax: interrupted after {done_updates} updates; metrics so far are in {writer.run_dir}")
        finally:
            bar.close()

        average = np.where(
            per_seed_curve_points > 0, per_seed_curve_sum / np.maximum(per_seed_curve_points, 1), math.nan
        )
        final = final_rewards(state)
        first = jax.tree.map(lambda x: x[0], state.params)
        total_steps = done_updates * config.steps_per_update * config.seeds
        summary = {
            "status": status,
            "env": config.env,
            "policy": config.policy,
            "backend": config.backend,
            "seeds": list(range(1, config.seeds + 1)),
            "updates": done_updates,
            "env_steps_per_seed": done_updates * config.steps_per_update,
            "wall_seconds": time.perf_counter() - start,
            "compile_seconds": compile_seconds,
            "env_steps_per_second": total_steps / run_seconds if run_seconds > 0 else math.nan,
            "peak_memory_mb": peak_memory_mb(),
            "param_counts": {
                "policy": param_count(first["policy"]) + param_count(first["log_std"]),
                "value": param_count(first["value"]),
            },
            "per_seed": {
                str(seed): {"average_reward": float(average[i]), "final_reward": float(final[i])}
                for i, seed in enumerate(range(1, config.seeds + 1))
            },
            "mean": {
                "average_reward": _nanmean(average),
                "final_reward": _nanmean(final),
            },
        }
        writer.write_summary(summary)
    finally:
        writer.close()
    log(
        f"pi_jax: {status}; {summary['env_steps_per_second']:.0f} env steps/s, compile "
        f"{compile_seconds:.0f} s, mean average reward {summary['mean']['average_reward']:.1f}, "
        f"final reward {summary['mean']['final_reward']:.1f}"
    )
    return state, summary


def _nanmean(values: np.ndarray) -> float:
    finite = values[np.isfinite(values)]
    return float(finite.mean()) if finite.size else math.nan
