"""Throughput benchmark: `python -m pi_jax.bench [--env hopper ...] [--policy pi] [--seeds 5] [--updates N]`.

Measures, in one run on one machine, for each task given (`--env Hopper-v5 brax-hopper`: a
Gymnasium task beside brax's), each base config given (`--config paper acktr_cont`: PPO beside
ACKTR) and each physics given (`--physics mujoco mjx`: C MuJoCo beside MJX; brax's tasks run on
their own pipeline whatever it says), every task under every config on every physics:
  1. physics-only throughput of the trainer's own environment layer (`pi_jax.tasks.envs.Env`, with
     the config's solver setting), random actions in [-1, 1], inside one compiled `lax.scan`:
     all seeds x envs in one vmapped batch, and the same total envs split into groups that run
     one after another (`lax.map`), on one device and split over the devices the trainer uses
     (one CPU device per core, `pi_jax.run.devices`), to find the best layout on this machine;
  2. the trainer's throughput (env steps per second, all seeds, compile excluded), and the
     seconds of one update's acting and learning phases timed apart, with the learning phase's
     achieved GFLOP/s (PPO: its FLOPs counted from the config, `pi_jax.models.flops`);
  3. the trainer's compile time;
  4. peak resident memory;
  5. on C MuJoCo, the batch API's own rate from plain Python (`mujoco.batch.Batch.step`, no
     program around it) for each layout's batch sizes and threads, and the in-program physics as
     a share of it.
Every timing is the fastest of three calls of a compiled function after two untimed ones (MJX
>= 3.3.3 may compile a function a second time when fed its own output), because single calls
vary from run to run on a shared machine. It prints each figure and writes them as JSON (one
object; a list of them for several tasks), then prints them as one markdown table.
`python -m pi_jax.bench --table JSON [JSON ...] [--out FILE.md] [--readme DOC]` makes that table
from saved results (pi_jax.analysis.bench_table), and copies it into DOC's generated block.
On a GPU, give a larger batch with `--envs-per-seed N` and `--set rollout_batching=vmap`.
This is a benchmark, not a test: nothing asserts a speed.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

import pi_jax


def best_time(fn, state, *args, repeats: int = 3) -> tuple[float, object]:
    """Seconds of the fastest of `repeats` calls of fn(state, *args) -> state, after two
    untimed calls; each output is fed back in (MJX >= 3.3.3 may compile a function a second
    time when fed its own output, so the second call is never timed)."""
    import jax

    for _ in range(2):
        state = jax.block_until_ready(fn(state, *args))
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        state = jax.block_until_ready(fn(state, *args))
        best = min(best, time.perf_counter() - start)
    return best, state


def physics_throughput(env, groups: int, group_size: int, steps: int, num_devices: int = 1) -> float:
    """Env steps per second of `groups` x `group_size` envs, random actions.

    The groups are split over `num_devices` devices as the trainer splits seeds
    (`pi_jax.run.devices.split_seeds`, padding included); on each device its groups
    run one after another (`lax.map`), each group one vmapped batch.
    """
    import jax
    import jax.numpy as jnp

    from pi_jax.run.devices import split_seeds

    keys = jax.random.split(jax.random.PRNGKey(0), groups * group_size).reshape(groups, group_size, -1)
    state = jax.jit(jax.vmap(jax.vmap(env.reset)))(keys)

    def rollout(group_state, key):
        def step(s, k):
            action = jax.random.uniform(k, (group_size, env.action_size), minval=-1.0, maxval=1.0)
            s, info = jax.vmap(env.step)(s, action)
            return s, info.reward.sum()

        return jax.lax.scan(step, group_state, jax.random.split(key, steps))[0]

    def device_groups(group_states, key):
        group_keys = jax.random.split(key, jax.tree.leaves(group_states)[0].shape[0])
        return jax.lax.map(lambda xs: rollout(*xs), (group_states, group_keys))

    run = split_seeds(device_groups, groups, jax.local_devices()[:num_devices])
    seconds, _ = best_time(run, state, jnp.asarray(jax.random.PRNGKey(1)))
    return groups * group_size * steps / seconds


def trainer_throughput(config, updates: int) -> dict:
    import jax.numpy as jnp

    from pi_jax.config import as_run
    from pi_jax.models import flops
    from pi_jax.run.experiment import build_program, seed_keys

    config = as_run(config.replace(updates_per_chunk=updates))
    program = build_program(config)
    lstm_loops = program.lstm_loops()
    state = program.place(program.init(seed_keys(config.seeds)))
    start = time.perf_counter()
    chunk = program.chunk.lower(state, jnp.int32(updates)).compile()
    compile_seconds = time.perf_counter() - start
    seconds, state = best_time(lambda s, n: chunk(s, n)[0], state, jnp.int32(updates))
    steps = updates * config.steps_per_update * config.seeds
    acting, learning = update_phases(program, state)
    env = program.trainer.env
    learning_flops = (
        flops.learning_flops(config, env.observation_size, env.action_size) if config.algorithm == "ppo" else None
    )
    return {
        "env_steps_per_second": steps / seconds,
        "compile_seconds": compile_seconds,
        "seconds_per_update": seconds / updates,
        "acting_seconds_per_update": acting,
        "learning_seconds_per_update": learning,
        **(
            {
                "learning_gflop_per_update": learning_flops / 1e9,
                "learning_gflop_per_second": learning_flops / 1e9 / learning,
            }
            if learning_flops
            else {}
        ),
        **(lstm_loops.record() if lstm_loops else {}),
    }


def update_phases(program, state) -> tuple[float, float]:
    """Seconds of one update's two phases, all seeds, split over devices as the trainer does:
    acting (`collect_seeds`) and learning (`learn_seeds`)."""
    from pi_jax.run.devices import split_seeds

    trainer, seeds = program.trainer, program.trainer.config.seeds
    collect = split_seeds(trainer.collect_seeds, seeds, program.devices, donate=False)
    learn = split_seeds(lambda inputs: trainer.learn_seeds(*inputs), seeds, program.devices, donate=False)
    acting, (state, data, keys, _) = best_time(lambda s: collect(s[0]), (state,))
    learning, _ = best_time(lambda s: (learn(s)[0], data, keys), (state, data, keys))
    return acting, learning


def physics_layouts(total: int, devices: int, sizes: list[int]) -> dict[str, tuple[int, int, int]]:
    """{name: (groups, group size, devices)} of the physics layouts to time: all `total` envs in one
    group and in groups of each size in `sizes` that divides `total`, on one device and on
    `devices`, wherever the groups split evenly over them. Every layout steps all `total` envs."""
    return {
        layout_name(total // g, g, d): (total // g, g, d)
        for d in sorted({1, devices})
        for g in [total, *(g for g in sizes if total % g == 0)]
        if (total // g) % d == 0
    }


def layout_name(groups: int, group_size: int, devices: int) -> str:
    """E.g. "5x32" (5 groups of 32 envs, one after another) or "6x32 on 2 devices"."""
    return f"{groups}x{group_size}" + (f" on {devices} devices" if devices > 1 else "")


def main(argv: list[str] | None = None) -> int:
    pi_jax.setup()  # before jax starts: XLA's CPU flags, MuJoCo's GL backend, the stderr filter
    parser = argparse.ArgumentParser(prog="python -m pi_jax.bench", description=__doc__.splitlines()[0])
    parser.add_argument("--env", nargs="+", default=["hopper"], help="one task or several, benched one after another")
    parser.add_argument("--policy", default="pi")
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--updates", type=int, default=8, help="updates per timed trainer call")
    parser.add_argument("--envs-per-seed", type=int, help="override num_envs (e.g. larger on a GPU)")
    parser.add_argument(
        "--config",
        nargs="+",
        default=["paper"],
        help="base config (file or preset); several are benched one after another",
    )
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override any config key, as in train.py (repeatable)",
    )
    parser.add_argument(
        "--physics",
        nargs="+",
        default=[None],
        choices=["mujoco", "mjx"],
        help="what steps the MuJoCo tasks; several are benched one after another (default: the machine's)",
    )
    parser.add_argument("--physics-steps", type=int, default=64, help="steps per timed physics call")
    parser.add_argument(
        "--groups",
        default="",
        help="group sizes, comma-separated; those dividing seeds x envs are run (default 16,32,64,128)",
    )
    parser.add_argument("--out", help="where to write the JSON (default: bench.json), or with --table the markdown")
    parser.add_argument("--table", nargs="+", metavar="JSON", help="only make the markdown table of these results")
    parser.add_argument(
        "--readme", metavar="DOC", action="append", default=[], help="with --table: refresh DOC's block of --out"
    )
    args = parser.parse_args(argv)

    from pi_jax.config import ConfigError
    from pi_jax.errors import UserError, exit_with_error

    if args.table:
        try:
            return write_table(args.table, args.out, args.readme)
        except UserError as error:
            exit_with_error(parser, error)
    if args.readme:
        exit_with_error(parser, ConfigError("--readme needs --table"))
    try:
        configs = bench_configs(args)
        if args.updates < 1 or args.physics_steps < 1:
            raise ConfigError("--updates and --physics-steps must be at least 1")
        from pi_jax.models import lstm_path

        lstm_path.check_setting()
    except UserError as error:
        exit_with_error(parser, error)

    from pi_jax.analysis.bench_table import bench_table

    results = [{"config": name, **bench(config, args)} for name, config in configs]
    out = args.out or "bench.json"
    with open(out, "w") as f:
        json.dump(results[0] if len(results) == 1 else results, f, indent=2)
    print(f"\n{bench_table(results)}written to {out}")
    return 0


def write_table(paths: list[str], out: str | None, documents: list[str]) -> int:
    """Prints the markdown table of the bench results in `paths`, writes it to `out` and copies
    it into the generated block of `out` in each of `documents`."""
    import pathlib

    from pi_jax.analysis import generated_blocks
    from pi_jax.analysis.bench_table import bench_table, read_results
    from pi_jax.errors import UserError

    if documents and not out:
        raise UserError("--readme needs --out FILE.md: the file its block names")
    table = bench_table(read_results(paths))
    print(table, end="")
    if out:
        pathlib.Path(out).write_text(table)
        for document in documents:
            generated_blocks.refresh(document, {pathlib.Path(out)})
            print(f"refreshed in {document}: {out}")
    return 0


def bench_configs(args) -> list[tuple[str, object]]:
    """(base config name, Config) of every task under every base config, in that order: the
    command line's --env, --policy, --seeds, --envs-per-seed and --set over each base."""
    from pi_jax import config as config_lib

    overrides = dict(config_lib.parse_override(text) for text in args.set)
    configs = []
    for name in args.config:
        base = config_lib.load(name)
        for env in args.env:
            for physics in dict.fromkeys(None if config_lib.is_brax_task(env) else p for p in args.physics):
                values = {"env": env, "policy": args.policy, "seeds": args.seeds, "physics": physics}
                if args.envs_per_seed:
                    values["num_envs"] = args.envs_per_seed
                configs.append((name, config_lib.from_dict({**values, **overrides}, base=base)))
    return configs


def batch_api_throughput(env, groups: int, group_size: int, steps: int, num_devices: int) -> float:
    """Env steps per second of C MuJoCo's batch API from plain Python on a layout: each device's
    groups one `Batch` call after another, with the threads the program's calls get, the devices'
    batches side by side on as many Python threads (the calls release the GIL). An env step is
    `ctrl` written and `frame_skip` substeps, from the program's own reset states (the batch has
    no health check to reset a fallen body, so each timed call restarts from them: a body left
    lying steps slower, with more contacts); no observation is computed."""
    import concurrent.futures

    import jax
    import mujoco.batch

    task, threads = env.brax_env, env.physics_threads
    keys = jax.random.split(jax.random.PRNGKey(0), group_size)
    starts = np.asarray(jax.jit(jax.vmap(env.reset))(keys).core.pipeline_state.rows).view(np.float64)
    rng = np.random.default_rng(0)
    batches = [mujoco.batch.Batch(task.mj_model, group_size, nthread=threads) for _ in range(num_devices)]
    per_device = -(-groups // num_devices)

    def run(batch):
        for _ in range(per_device):
            batch.state[:] = starts
            for _ in range(steps):
                batch.ctrl = rng.uniform(-1.0, 1.0, (group_size, task.mj_model.nu))  # clamped to ctrlrange
                batch.step(nstep=task._n_frames)

    with concurrent.futures.ThreadPoolExecutor(num_devices) as pool:
        list(pool.map(run, batches))  # untimed: first calls
        start = time.perf_counter()
        list(pool.map(run, batches))
        seconds = time.perf_counter() - start
    return per_device * num_devices * group_size * steps / seconds


def bench(config, args) -> dict:
    """Every figure of the module docstring for one config; prints them as it goes."""
    physics = config.physics or "the machine's default physics"
    print(f"{config.env} / {config.policy} / {config.algorithm}, {config.seeds} seeds, {physics}:", flush=True)
    from pi_jax.run.devices import seed_devices
    from pi_jax.run.resources import peak_memory_mb
    from pi_jax.tasks.envs import Env

    env = Env.from_config(config)
    total = config.seeds * config.num_envs
    devices = len(seed_devices(config.seeds))
    sizes = [int(g) for g in args.groups.split(",") if g] or [16, 32, 64, 128]
    candidates = physics_layouts(total, devices, sizes)
    trainer_spec = (  # (groups, group size, devices) of the trainer's own acting
        (1, total, 1)
        if config.rollout_batching == "vmap" and devices == 1
        else (config.seeds, config.num_envs, devices)
        if config.rollout_batching == "map"
        else None  # vmapped seeds on several devices: no physics-only counterpart here
    )
    trainer_layout = layout_name(*trainer_spec) if trainer_spec else None
    if trainer_spec:
        candidates.setdefault(trainer_layout, trainer_spec)
    layouts, batch_api = {}, {}
    for name, (groups, group, num_devices) in candidates.items():
        layouts[name] = physics_throughput(env, groups, group, args.physics_steps, num_devices)
        print(f"physics only, {total} envs as {name}: {layouts[name]:,.0f} env steps/s", flush=True)
        if env.physics == "mujoco":
            batch_api[name] = batch_api_throughput(env, groups, group, args.physics_steps, num_devices)
            print(
                f"  the batch API from plain Python on that layout: {batch_api[name]:,.0f} env steps/s "
                f"(in the program: {layouts[name] / batch_api[name]:.0%})",
                flush=True,
            )
    trainer = trainer_throughput(config, args.updates)
    best_layout = max(layouts, key=layouts.get)
    result = {
        "env": config.env,
        "policy": config.policy,
        "seeds": config.seeds,
        "envs_per_seed": config.num_envs,
        "backend": env.backend,
        "physics": env.physics,
        "physics_threads": env.physics_threads,
        "ls_iterations": int(env.brax_env.sys.opt.ls_iterations),
        "physics_env_steps_per_second": layouts,
        **({"batch_api_env_steps_per_second": batch_api} if batch_api else {}),
        "rollout_batching": config.rollout_batching,
        "devices": devices,
        "trainer_layout": trainer_layout,
        "best_physics_layout": best_layout,
        "trainer": trainer,
        "trainer_vs_best_physics": trainer["env_steps_per_second"] / layouts[best_layout],
        "trainer_vs_physics_at_trainer_layout": trainer["env_steps_per_second"]
        / layouts.get(trainer_layout, float("nan"))
        if trainer_layout
        else None,
        "peak_memory_mb": peak_memory_mb(),
    }
    print(
        f"trainer: one update of all seeds takes {trainer['seconds_per_update']:.2f} s; acting alone "
        f"{trainer['acting_seconds_per_update']:.2f} s, learning alone {trainer['learning_seconds_per_update']:.2f} s"
        + (
            f" ({trainer['learning_gflop_per_update']:.1f} GFLOP, {trainer['learning_gflop_per_second']:.0f} GFLOP/s)"
            if "learning_gflop_per_second" in trainer
            else ""
        )
        + (f"; LSTM loops: {trainer['lstm_loops']} ({trainer['lstm_loops_reason']})" if "lstm_loops" in trainer else "")
    )
    print(
        f"trainer: {trainer['env_steps_per_second']:,.0f} env steps/s, compile {trainer['compile_seconds']:.0f} s; "
        f"{result['trainer_vs_best_physics']:.0%} of the best physics-only layout ({best_layout}); "
        f"peak memory {result['peak_memory_mb']:,.0f} MB"
    )
    return result


if __name__ == "__main__":
    sys.exit(main())
