"""The training driver: builds the compiled program and runs it chunk by chunk.

A run is: open it (new, or resumed from a checkpoint), compile, run chunks (writing
metrics and checkpoints between them), summarise. Host-side work happens only between
compiled chunks of `config.updates_per_chunk` updates, never per environment step.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import math
import pathlib
import time
from collections.abc import Sequence
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from pi_jax.config import Config, as_run
from pi_jax.console.terminal import Progress, StopRequests
from pi_jax.learners.acktr.trainer import ACKTRTrainer
from pi_jax.learners.onpolicy.trainer import OnPolicyTrainer, TrainState
from pi_jax.learners.ppo.trainer import PPOTrainer
from pi_jax.models import lstm_path
from pi_jax.models.networks import param_count
from pi_jax.run import checkpoints, versions
from pi_jax.run.devices import idle_devices_note, replicated, seed_devices, split_seeds
from pi_jax.run.directory import RunWriter, exclusive, read_metrics, read_summary
from pi_jax.run.metrics import LearningCurves, all_finite, final_rewards, table_metrics
from pi_jax.run.resources import peak_memory_mb
from pi_jax.run.segments import run_segments
from pi_jax.tasks.envs import Env


def seed_keys(seeds: int | Sequence[int]) -> jax.Array:
    """PRNG keys of `seeds` (a list of seed numbers, or N: seeds 1..N), stacked [S, 2]; seed s
    uses PRNGKey(s), so a seed starts the same whichever seeds it is trained with."""
    numbers = range(1, seeds + 1) if isinstance(seeds, int) else seeds
    return jnp.stack([jax.random.PRNGKey(seed) for seed in numbers])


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

    trainer: OnPolicyTrainer
    init: Any
    chunk: Any
    devices: list
    """The devices the seeds are split over (`pi_jax.run.devices`)."""

    def lstm_loops(self) -> lstm_path.Choice | None:
        """The path the program's LSTM loops take on its devices (None without an LSTM). On the
        CPU the first call builds the C++ kernel and, once per machine, times it against XLA's loops."""
        if not self.trainer.policy.is_recurrent:
            return None
        return lstm_path.describe(self.trainer.config.lstm_hidden_size, self.devices[0].platform)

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
        keys = seed_keys(config.seed_numbers)
        with concurrent.futures.ThreadPoolExecutor(max_workers=1) as pool:
            init = None if state is not None else pool.submit(self.init.lower(keys).compile)
            chunk = self.chunk.lower(self.abstract_state(config.seeds), jnp.int32(config.updates_per_chunk)).compile()
            if init is not None:
                state = init.result()(keys)
        return chunk, self.place(state)

    def abstract_state(self, num_seeds: int):
        """Shapes and dtypes of the [S]-seed TrainState, without computing it."""
        return jax.eval_shape(self.init, seed_keys(num_seeds))


TRAINERS = {"ppo": PPOTrainer, "acktr": ACKTRTrainer}
"""The learner of each `config.algorithm`; both act, normalise and chunk with the shared on-policy program
(`pi_jax.learners.onpolicy.trainer.OnPolicyTrainer`)."""


def build_program(config: Config) -> Program:
    env = Env.from_config(config)
    trainer = TRAINERS[config.algorithm](config, env)
    devices = seed_devices(config.seeds)
    init = jax.jit(jax.vmap(trainer.init), compiler_options=INIT_COMPILER_OPTIONS)
    chunk = split_seeds(trainer.run_chunk, config.seeds, devices)
    program = Program(trainer, init, chunk, devices)
    program.lstm_loops()  # decided now, before anything traces: the trace only reads the answer
    return program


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
    """Trains `config.seed_numbers` in one program and writes the run directory.

    With `resume`, continues `run_dir` from its latest checkpoint, or from the one of
    update `from_update` (the caller has checked that `config` matches it); newer
    checkpoints are moved to RUN_DIR/discarded_checkpoints/. `stop_after_updates` stops the run as an
    interrupt would, after that many updates in total (for tests and
    experiments). Returns the final TrainState (leading seed axis [S]) and the summary.
    Refuses (ConfigError) a run directory that another process is training.
    """
    run_dir = pathlib.Path(run_dir)
    with exclusive(run_dir):
        return _train(
            as_run(config),
            run_dir,
            resume=resume,
            from_update=from_update,
            progress=progress,
            tensorboard=tensorboard,
            stop_after_updates=stop_after_updates,
            log=log,
        )


def _train(
    config: Config,
    run_dir: pathlib.Path,
    *,
    resume: bool,
    from_update: int | None,
    progress: bool,
    tensorboard: bool,
    stop_after_updates: int | None,
    log,
) -> tuple[TrainState, dict[str, Any]]:
    start = time.perf_counter()
    program = build_program(config)
    run = open_run(program, run_dir, resume, from_update, tensorboard, log)
    try:
        chunk, compile_seconds, lstm_loops = compile_run(run, start, log)
        run_chunks(run, chunk, start, stop_after_updates, progress, log)
        summary = summarise(run, start, compile_seconds, lstm_loops)
        run.writer.write_summary(summary)
    finally:
        run.writer.close()
        run.manager.close()
    log(
        f"pi_jax: {run.status}; {summary['env_steps_per_second']:.0f} env steps/s, compile "
        f"{compile_seconds:.0f} s, mean average reward {summary['mean']['average_reward']:.1f}, "
        f"final reward {summary['mean']['final_reward']:.1f}"
    )
    return run.state, summary


@dataclasses.dataclass
class Run:
    """One run as the driver sees it between compiled chunks."""

    program: Program
    run_dir: pathlib.Path
    manager: Any
    """The orbax CheckpointManager of RUN_DIR/checkpoints."""
    writer: RunWriter
    curves: LearningCurves
    state: TrainState | None
    """All seeds' state [S]; None until a new run's init has run."""
    done_updates: int
    last_saved: int | None
    """The update of the newest checkpoint, None before the first."""
    status: str = "completed"
    run_seconds: float = 0.0
    """Seconds inside compiled chunks in this process (for env steps per second)."""
    run_updates: int = 0

    @property
    def config(self) -> Config:
        return self.program.trainer.config

    def save(self) -> None:
        env = self.program.trainer.env
        self.last_saved = checkpoints.save(self.manager, self.state, self.config, env.observation_size, env.action_size)


def open_run(
    program: Program, run_dir: pathlib.Path, resume: bool, from_update: int | None, tensorboard: bool, log
) -> Run:
    """A new run directory, or one resumed from its checkpoint (read whole before anything
    is written: a bad checkpoint must leave the run directory untouched)."""
    config = program.trainer.config
    manager = checkpoints.open_manager(run_dir, keep=config.keep_checkpoints, create=not resume)
    if resume:
        done_updates = checkpoints.step_to_restore(manager, from_update)
        state = checkpoints.restore_train_state(manager, done_updates, program.abstract_state(config.seeds))
        curves = LearningCurves.from_metrics_file(run_dir, config.seed_numbers, done_updates)
        discarded = checkpoints.discard_after(run_dir, done_updates)
        if discarded:
            manager.reload()
            log(
                f"pi_jax: moved the checkpoints of updates {', '.join(map(str, discarded))} "
                f"to {run_dir / 'discarded_checkpoints'}"
            )
    else:
        done_updates, state = 0, None  # initialised while the chunk compiles
        curves = LearningCurves(config.seeds)
    writer = RunWriter(run_dir, config, tensorboard=tensorboard, resume_after_update=done_updates if resume else None)
    log(
        f"pi_jax: {config.env} ({program.trainer.env.physics}) / {config.policy} / {config.algorithm.upper()}, "
        f"{config.seeds} seed(s), {config.num_updates} updates of {config.num_envs} envs x "
        f"{config.rollout_length} steps per seed, on {len(program.devices)} "
        f"{program.devices[0].platform.upper()} device(s) -> {run_dir}"
        + (f" (resuming after update {done_updates})" if resume else "")
    )
    note = idle_devices_note(config.seeds, len(jax.local_devices()))
    if note:
        log(note)
    last_saved = done_updates if resume else None
    return Run(program, run_dir, manager, writer, curves, state, done_updates, last_saved)


def compile_run(run: Run, start: float, log):
    """Compiles the chunk (and a new run's init, then runs it); (chunk, seconds, the LSTM's path
    `lstm_path.Choice` or None without an LSTM)."""
    slow = run.program.trainer.env.physics == "mjx" and run.program.devices[0].platform == "cpu"
    log("compiling the training program" + (" (MJX on a CPU takes a minute)..." if slow else "..."))
    chunk, run.state = run.program.compile(run.state)
    compile_seconds = time.perf_counter() - start  # all of it: build, trace, compile, init
    lstm_loops = run.program.lstm_loops()
    log(f"compiled in {compile_seconds:.0f} s" + (f"; LSTM loops: {lstm_loops}" if lstm_loops else ""))
    if run.last_saved is not None:  # resumed
        note = lstm_path_change(read_summary(run.run_dir), lstm_loops)
        if note:
            log(note)
    return chunk, compile_seconds, lstm_loops


def lstm_path_change(previous_summary: dict | None, current: lstm_path.Choice | None) -> str | None:
    """A note when a resumed run's LSTM loops differ from those its last process ran: the two
    agree to about 1e-7, so the run goes on within float rounding of itself, not bit for bit."""
    previous = (previous_summary or {}).get("lstm_loops")
    if current is None or previous is None or previous == current.path:
        return None
    setting = "kernel" if previous == lstm_path.KERNEL else "xla"
    return (
        f"pi_jax: this run's last process ran the LSTM loops as {previous}, this one as {current.path} "
        f"({current.reason}); it continues within float rounding, not bit for bit "
        f"(PI_JAX_LSTM_KERNEL={setting} runs {previous} again)"
    )


def run_chunks(run: Run, chunk, start: float, stop_after_updates: int | None, progress: bool, log) -> None:
    """Runs chunks to the end (or to `stop_after_updates`, a NaN, or a stop request), writing
    metrics after each and checkpoints as configured; always ends with a checkpoint of the
    last good state."""
    config = run.config
    steps_per_round = config.steps_per_update * config.seeds
    bar = Progress(config.num_updates * steps_per_round, run.done_updates * steps_per_round, progress)
    target = min(config.num_updates, stop_after_updates or config.num_updates)
    stops = StopRequests()
    with stops.installed():
        try:
            while run.done_updates < target:
                n = min(config.updates_per_chunk, target - run.done_updates)
                chunk_start = time.perf_counter()
                new_state, metrics = chunk(run.state, jnp.int32(n))
                metrics = jax.tree.map(lambda x, n=n: np.asarray(x)[:, :n], jax.device_get(metrics))
                run.run_seconds += time.perf_counter() - chunk_start
                if not (all_finite(metrics["loss"]) and all_finite(new_state.params)):
                    # The previous state was donated to the chunk; the diverged one is
                    # kept in memory for the summary but never saved.
                    run.state, run.status = new_state, "diverged"
                    log(
                        f"pi_jax: NaN or infinity in the loss or parameters within updates "
                        f"{run.done_updates + 1}-{run.done_updates + n}; stopped. The last good checkpoint "
                        f"is update {run.last_saved}"
                        if run.last_saved is not None
                        else "pi_jax: NaN or infinity in the loss or parameters; stopped before any checkpoint"
                    )
                    break
                run.state = new_state
                run.writer.append(run.done_updates + 1, metrics, time.perf_counter() - start)
                run.curves.add(metrics["episode_return"], metrics["episodes"] > 0)
                run.done_updates += n
                run.run_updates += n
                bar.update(n * steps_per_round, run.curves.latest)
                if run.done_updates // config.checkpoint_every > (run.done_updates - n) // config.checkpoint_every:
                    run.save()
                if stops.requested:
                    break
        finally:
            bar.close()
        if run.status != "diverged" and run.done_updates < config.num_updates:
            run.status = "interrupted"
        if run.status != "diverged" and run.last_saved != run.done_updates:
            run.save()
    if run.status == "interrupted":
        log(
            f"pi_jax: stopped after update {run.done_updates} of {config.num_updates}; "
            f"checkpoint saved. Resume with: python train.py --resume {run.run_dir}"
        )


def summarise(run: Run, start: float, compile_seconds: float, lstm_loops: lstm_path.Choice | None) -> dict[str, Any]:
    """summary.json: the run's status, totals, versions and the Table-1 metrics.

    A resumed run is trained in segments, one per process (`segments`: each one's updates and
    times, pi_jax/run/segments.py). `wall_seconds` and `compile_seconds` add up every segment;
    `env_steps_per_second` is the last segment's, since segments may run on different machines."""
    config = run.config
    first = jax.tree.map(lambda x: x[0], run.state.params)
    steps = run.run_updates * config.steps_per_update * config.seeds
    resumed_from = run.done_updates - run.run_updates
    this = {
        "first_update": resumed_from + 1,
        "last_update": run.done_updates,
        "wall_seconds": time.perf_counter() - start,
        "compile_seconds": compile_seconds,
        "env_steps_per_second": steps / run.run_seconds if run.run_seconds > 0 else math.nan,
    }
    segments = (
        run_segments(read_summary(run.run_dir), read_metrics(run.run_dir), this, config.steps_per_update * config.seeds)
        if resumed_from > 0
        else [this]
    )
    return {
        "status": run.status,
        "env": config.env,
        "policy": config.policy,
        "algorithm": config.algorithm,
        "backend": config.backend,
        "physics": run.program.trainer.env.physics,
        **(lstm_loops.record() if lstm_loops else {}),
        "seeds": config.seed_numbers,
        "updates": run.done_updates,
        "env_steps_per_seed": run.done_updates * config.steps_per_update,
        "wall_seconds": sum(segment.get("wall_seconds", 0.0) for segment in segments),
        "compile_seconds": sum(segment.get("compile_seconds", 0.0) for segment in segments),
        "env_steps_per_second": this["env_steps_per_second"],
        "segments": segments,
        "peak_memory_mb": peak_memory_mb(),
        "versions": versions.installed(),
        "param_counts": {
            "policy": param_count(first["policy"]) + param_count(first["log_std"]),
            "value": param_count(first["value"]),
        },
        "latest_checkpoint": run.last_saved,
        **table_metrics(config.seed_numbers, run.curves.average(), final_rewards(run.state)),
    }
