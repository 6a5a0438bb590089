"""The training driver: builds the compiled program and runs it chunk by chunk.

Host-side work (progress, files, checkpoints) happens only between compiled
chunks of `config.updates_per_chunk` updates, never per environment step.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import dataclasses
import math
import pathlib
import resource
import signal
import sys
import time
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from pi_jax import checkpoints, lstm_kernel, versions
from pi_jax.config import Config, as_run
from pi_jax.devices import replicated, seed_devices, split_seeds
from pi_jax.envs import Env
from pi_jax.networks import param_count
from pi_jax.ppo.trainer import RECENT_EPISODES, PPOTrainer, TrainState
from pi_jax.run_dir import RunWriter, exclusive, read_metrics


def seed_keys(num_seeds: int) -> jax.Array:
    """PRNG keys of seeds 1..num_seeds, stacked [S, 2] (seed s uses PRNGKey(s))."""
    return jnp.stack([jax.random.PRNGKey(seed) for seed in range(1, num_seeds + 1)])


INIT_COMPILER_OPTIONS = {"xla_backend_optimization_level": 1}
"""How the init program is compiled: it runs once per run, so less optimisation is enough.

It computes the same parameters, positions and velocities bit for bit; only
quantities derived from those round differently (brax's body velocities), and
MJX's step recomputes them rather than reading them, so training is unchanged
(`tests/test_trainer.py` compares the state after one chunk). Level 0 would
round the initial parameters differently. Timings: docs/performance.md.
"""


@dataclasses.dataclass
class Program:
    """The pieces of one config: `init(keys [S, 2])` and `chunk(state, num_updates)`, jitted."""

    trainer: PPOTrainer
    init: Any
    chunk: Any
    devices: list
    """The devices the seeds are split over (`pi_jax.devices`)."""

    def place(self, state: TrainState) -> TrainState:
        """`state` where `chunk` (compiled ahead of time, so strict about it) wants it."""
        return jax.device_put(state, replicated(self.devices))

    def compile(self, state: TrainState | None = None):
        """Compiles `chunk` ahead of time and returns (compiled chunk, `state` placed for it).

        For a new run (`state` None) `init` is compiled at the same time on a second
        thread (XLA compiles without holding the GIL), then run. Tracing stays on
        this thread.
        """
        config = self.trainer.config
        keys = seed_keys(config.seeds)
        with concurrent.futures.ThreadPoolExecutor(max_workers=1) as pool:
            init = None if state is not None else pool.submit(self.init.lower(keys).compile)
            chunk = self.chunk.lower(
                self.abstract_state(config.seeds), jnp.int32(config.updates_per_chunk)
            ).compile()
            if init is not None:
                state = init.result()(keys)
        return chunk, self.place(state)

    def abstract_state(self, num_seeds: int):
        """Shapes and dtypes of the [S]-seed TrainState, without computing it."""
        return jax.eval_shape(self.init, seed_keys(num_seeds))


def build_program(config: Config) -> Program:
    env = Env.from_config(config)
    trainer = PPOTrainer(config, env)
    if trainer.policy.is_recurrent:
        lstm_kernel.build_in_background()  # g++ runs while the program traces
    init = jax.jit(jax.vmap(trainer.init), compiler_options=INIT_COMPILER_OPTIONS)
    devices = seed_devices(config.seeds)
    chunk = split_seeds(trainer.run_chunk, config.seeds, devices)
    return Program(trainer, init, chunk, devices)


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


class LearningCurves:
    """Per-seed running sums of the learning curve, for `average_reward`, plus the latest point."""

    def __init__(self, num_seeds: int):
        self.sums = np.zeros(num_seeds)
        self.points = np.zeros(num_seeds)
        self.latest = np.full(num_seeds, math.nan)

    def add(self, episode_return: np.ndarray, has_episodes: np.ndarray) -> None:
        """Adds K updates of [S, K] means (only where an episode finished)."""
        self.sums += np.where(has_episodes, np.asarray(episode_return, np.float64), 0.0).sum(1)
        self.points += has_episodes.sum(1)
        for s, row in enumerate(has_episodes):
            finished = np.flatnonzero(row)
            if finished.size:
                self.latest[s] = episode_return[s, finished[-1]]

    @classmethod
    def from_metrics_file(cls, run_dir: pathlib.Path, num_seeds: int, last_update: int) -> "LearningCurves":
        """Rebuilds the sums from the rows of metrics.csv up to `last_update` (when resuming
        from that update's checkpoint; later rows are dropped and trained again)."""
        curves = cls(num_seeds)
        for row in read_metrics(run_dir):
            if row["episodes"] > 0 and row["update"] <= last_update:
                s = int(row["seed"]) - 1
                value = float(np.float32(row["episode_return"]))  # the float32 the program returned
                curves.sums[s] += value
                curves.points[s] += 1
                curves.latest[s] = value
        return curves

    def average(self) -> np.ndarray:
        return np.where(self.points > 0, self.sums / np.maximum(self.points, 1), math.nan)


class Progress:
    """A tqdm bar over env steps (all seeds), with the latest return per seed."""

    def __init__(self, total_steps: int, done_steps: int, enabled: bool):
        from tqdm.auto import tqdm

        self.bar = tqdm(
            total=total_steps, initial=done_steps, unit="step", unit_scale=True,
            dynamic_ncols=True, disable=not enabled, file=sys.stderr, desc="training",
        )

    def update(self, steps: int, latest_returns: np.ndarray) -> None:
        shown = " ".join("-" if math.isnan(r) else f"{r:.0f}" for r in latest_returns)
        self.bar.set_postfix_str(f"return/seed [{shown}]", refresh=False)
        self.bar.update(steps)

    def close(self) -> None:
        self.bar.close()


class StopRequests:
    """Turns SIGINT, SIGTERM and SIGUSR1/2 into a request to stop after the current chunk.

    The compiled chunk is left to finish (its input buffers are donated, so
    abandoning it would lose the state); a second Ctrl-C stops at once. SIGUSR1/2
    are what clusters send before a job's time runs out or it is preempted
    (SLURM's `--signal`, submitit's USR2), and their default action would kill the
    run without a checkpoint.
    """

    SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGUSR1, signal.SIGUSR2)

    def __init__(self):
        self.requested: str | None = None

    def _handle(self, signum, frame):
        if self.requested is not None and signum == signal.SIGINT:
            raise KeyboardInterrupt
        self.requested = signal.Signals(signum).name
        print(f"\npi_jax: {self.requested} received; saving after the current chunk "
              "(Ctrl-C again to stop at once)", file=sys.stderr, flush=True)

    @contextlib.contextmanager
    def installed(self):
        import threading

        if threading.current_thread() is not threading.main_thread():
            yield self
            return
        previous = {sig: signal.signal(sig, self._handle) for sig in self.SIGNALS}
        try:
            yield self
        finally:
            for sig, handler in previous.items():
                signal.signal(sig, handler)


def all_finite(tree) -> bool:
    return all(bool(np.isfinite(np.asarray(x)).all()) for x in jax.tree.leaves(tree))


def train(
    config: Config,
    run_dir: str | pathlib.Path,
    *,
    resume: bool = False,
    from_update: int | None = None,
    progress: bool = True,
    tensorboard: bool = True,
    stop_after_updates: int | None = None,
    log=print,
) -> tuple[TrainState, dict[str, Any]]:
    """Trains seeds 1..config.seeds in one program and writes the run directory.

    With `resume`, continues `run_dir` from its latest checkpoint, or from the one of
    update `from_update` (the caller has checked that `config` matches it); newer
    checkpoints are moved to RUN_DIR/discarded_checkpoints/. `stop_after_updates` stops the run as an
    interrupt would, after that many updates in total (for tests and
    experiments). Returns the final TrainState (leading seed axis [S]) and the summary.
    Refuses (ConfigError) a run directory that another process is training.
    """
    run_dir = pathlib.Path(run_dir)
    with exclusive(run_dir):
        return _train(as_run(config), run_dir, resume=resume, from_update=from_update, progress=progress,
                      tensorboard=tensorboard, stop_after_updates=stop_after_updates, log=log)


def _train(config: Config, run_dir: pathlib.Path, *, resume: bool, from_update: int | None, progress: bool,
           tensorboard: bool, stop_after_updates: int | None, log) -> tuple[TrainState, dict[str, Any]]:
    start = time.perf_counter()
    program = build_program(config)
    env = program.trainer.env
    mngr = checkpoints.manager(run_dir, keep=config.keep_checkpoints, create=not resume)
    if resume:  # read everything first: a bad checkpoint must leave the run directory untouched
        done_updates = checkpoints.resolve_step(mngr, from_update)
        state = checkpoints.restore_train_state(mngr, done_updates, program.abstract_state(config.seeds))
        curves = LearningCurves.from_metrics_file(run_dir, config.seeds, done_updates)
        discarded = checkpoints.discard_after(run_dir, done_updates)
        if discarded:
            mngr.reload()
            log(f"pi_jax: moved the checkpoints of updates {', '.join(map(str, discarded))} "
                f"to {run_dir / 'discarded_checkpoints'}")
    else:
        done_updates, state = 0, None  # initialised while the chunk compiles
        curves = LearningCurves(config.seeds)
    writer = RunWriter(run_dir, config, tensorboard=tensorboard,
                       resume_after_update=done_updates if resume else None)
    platform = program.devices[0].platform
    log(
        f"pi_jax: {config.env} ({config.backend}) / {config.policy}, {config.seeds} seed(s), "
        f"{config.num_updates} updates of {config.num_envs} envs x {config.rollout_length} steps "
        f"per seed, on {len(program.devices)} {platform.upper()} device(s) -> {run_dir}"
        + (f" (resuming after update {done_updates})" if resume else "")
    )
    try:
        log("compiling the training program (MJX on a CPU takes a minute)...")
        chunk, state = program.compile(state)
        compile_seconds = time.perf_counter() - start  # all of it: build, trace, compile, init
        # Asked only now: before the trace, it would wait for a first build of the kernel (g++,
        # started in `build_program`) instead of letting it run while the program traces.
        lstm_loops = lstm_kernel.describe(platform) if program.trainer.policy.is_recurrent else None
        log(f"compiled in {compile_seconds:.0f} s" + (f"; LSTM loops: {lstm_loops}" if lstm_loops else ""))

        def save(state) -> int:
            return checkpoints.save(mngr, state, config, env.observation_size, env.action_size)

        last_saved = done_updates if resume else None
        steps_per_round = config.steps_per_update * config.seeds
        bar = Progress(config.num_updates * steps_per_round, done_updates * steps_per_round, progress)
        run_seconds, run_updates, status = 0.0, 0, "completed"
        target = min(config.num_updates, stop_after_updates or config.num_updates)
        stops = StopRequests()
        with stops.installed():
            try:
                while done_updates < target:
                    n = min(config.updates_per_chunk, target - done_updates)
                    chunk_start = time.perf_counter()
                    new_state, metrics = chunk(state, jnp.int32(n))
                    metrics = jax.tree.map(lambda x: np.asarray(x)[:, :n], jax.device_get(metrics))
                    run_seconds += time.perf_counter() - chunk_start
                    if not (all_finite(metrics["loss"]) and all_finite(new_state.params)):
                        # The previous state was donated to the chunk; the diverged one is
                        # kept in memory for the summary but never saved.
                        state, status = new_state, "diverged"
                        log(f"pi_jax: NaN or infinity in the loss or parameters within updates "
                            f"{done_updates + 1}-{done_updates + n}; stopped. The last good checkpoint "
                            f"is update {last_saved}" if last_saved is not None else
                            "pi_jax: NaN or infinity in the loss or parameters; stopped before any checkpoint")
                        break
                    state = new_state
                    writer.append(done_updates + 1, metrics, time.perf_counter() - start)
                    curves.add(metrics["episode_return"], metrics["episodes"] > 0)
                    done_updates += n
                    run_updates += n
                    bar.update(n * steps_per_round, curves.latest)
                    if done_updates // config.checkpoint_every > (done_updates - n) // config.checkpoint_every:
                        last_saved = save(state)
                    if stops.requested:
                        break
            finally:
                bar.close()
            if status != "diverged" and done_updates < config.num_updates:
                status = "interrupted"
            if status != "diverged" and last_saved != done_updates:
                last_saved = save(state)
        if status == "interrupted":
            log(f"pi_jax: stopped after update {done_updates} of {config.num_updates}; "
                f"checkpoint saved. Resume with: python train.py --resume {run_dir}")

        first = jax.tree.map(lambda x: x[0], state.params)
        summary = {
            "status": status,
            "env": config.env,
            "policy": config.policy,
            "backend": config.backend,
            **({"lstm_loops": lstm_loops} if lstm_loops else {}),
            "seeds": list(range(1, config.seeds + 1)),
            "updates": done_updates,
            "env_steps_per_seed": done_updates * config.steps_per_update,
            "wall_seconds": time.perf_counter() - start,
            "compile_seconds": compile_seconds,
            "env_steps_per_second": run_updates * steps_per_round / run_seconds if run_seconds > 0 else math.nan,
            "peak_memory_mb": peak_memory_mb(),
            "versions": versions.installed(),
            "param_counts": {
                "policy": param_count(first["policy"]) + param_count(first["log_std"]),
                "value": param_count(first["value"]),
            },
            "latest_checkpoint": last_saved,
            **table_metrics(curves.average(), final_rewards(state)),
        }
        writer.write_summary(summary)
    finally:
        writer.close()
        mngr.close()
    log(
        f"pi_jax: {status}; {summary['env_steps_per_second']:.0f} env steps/s, compile "
        f"{compile_seconds:.0f} s, mean average reward {summary['mean']['average_reward']:.1f}, "
        f"final reward {summary['mean']['final_reward']:.1f}"
    )
    return state, summary


def table_metrics(average: np.ndarray, final: np.ndarray) -> dict[str, Any]:
    """The paper's Table-1 metrics, per seed and their mean over seeds."""
    return {
        "per_seed": {
            str(s + 1): {"average_reward": float(average[s]), "final_reward": float(final[s])}
            for s in range(len(average))
        },
        "mean": {"average_reward": _nanmean(average), "final_reward": _nanmean(final)},
    }


def _nanmean(values: np.ndarray) -> float:
    finite = values[np.isfinite(values)]
    return float(finite.mean()) if finite.size else math.nan
