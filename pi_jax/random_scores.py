"""What an untrained policy scores on each task: the floor of the normalised scores in reports.

    python -m pi_jax.random_scores [--env TASK ...] [--episodes N] [--seeds S] [--out FILE]

For each task, S untrained `mlp` policies of the `paper` preset (seed s initialised as training
seed s would be, observation statistics at identity) act for N full episodes each, sampling
their actions from the Gaussian (mean near 0, std exp(init_log_std) = 1, clipped to [-1, 1]):
a random policy, measured through the same evaluator as `python -m pi_jax.evaluate`. The mean
return over all S x N episodes is written to pi_jax/data/random_scores.csv (or --out; the rows
of other tasks are kept), which
`python -m pi_jax.report` reads to normalise each task's scores (pi_jax.analysis.aggregate_report.normalise).
"""

from __future__ import annotations

import argparse
import pathlib
import sys

import pi_jax
from pi_jax.analysis.random_scores import RANDOM_SCORES, with_new_scores, write_random_scores
from pi_jax.config import GYMNASIUM_TASKS, TASKS, canonical_task
from pi_jax.errors import UserError, exit_with_error


def untrained_returns(task: str, episodes: int, seeds: int, policy: str = "mlp"):
    """[seeds, episodes] returns of untrained `policy`s on `task`, actions sampled (stochastic)."""
    import jax
    import jax.numpy as jnp
    import numpy as np

    from pi_jax.console import quiet  # noqa: F401  (before brax: drops known, harmless messages)

    # isort: split
    from brax.training.acme import running_statistics, specs

    from pi_jax import config as config_lib
    from pi_jax.evaluation.episodes import build_evaluator
    from pi_jax.evaluation.policy import branch_weights
    from pi_jax.learners.onpolicy.trainer import OnPolicyTrainer
    from pi_jax.run.experiment import seed_keys
    from pi_jax.tasks.envs import Env

    config = config_lib.as_run(config_lib.load("paper").replace(env=task, policy=policy, seeds=seeds))
    trainer = OnPolicyTrainer(config, Env.from_config(config))  # init_params only: no learner needed
    obs_stats = running_statistics.init_state(specs.Array((trainer.env.observation_size,), jnp.float32))
    params = jax.vmap(trainer.init_params)(seed_keys(seeds))
    params = {"policy": params["policy"], "log_std": params["log_std"]}
    tree = {"params": params, "obs_stats": jax.tree.map(lambda x: np.stack([x] * seeds), obs_stats)}
    evaluator = build_evaluator(config, trainer.env.action_size, episodes, deterministic=False)
    keys = jax.vmap(lambda s: jax.random.fold_in(jax.random.PRNGKey(20_000), s))(np.arange(1, seeds + 1))
    return np.asarray(evaluator(tree, branch_weights(policy, "all"), keys))


def main(argv: list[str] | None = None) -> int:
    pi_jax.setup()  # before jax starts: XLA's CPU flags, MuJoCo's GL backend, the stderr filter
    parser = argparse.ArgumentParser(prog="python -m pi_jax.random_scores", description=__doc__.splitlines()[0])
    parser.add_argument(
        "--env", nargs="+", default=list(GYMNASIUM_TASKS), help="tasks (default: the paper's seven, Gymnasium's v5)"
    )
    parser.add_argument("--episodes", type=int, default=10, help="episodes per seed (default 10)")
    parser.add_argument("--seeds", type=int, default=5, help="untrained policies per task (default 5)")
    parser.add_argument("--out", default=str(RANDOM_SCORES), help=f"the CSV to write (default: {RANDOM_SCORES})")
    args = parser.parse_args(argv)
    args.env = [canonical_task(task) for task in args.env]
    unknown = [task for task in args.env if task not in TASKS]
    if unknown:
        exit_with_error(parser, f"unknown task {unknown[0]!r}; tasks: {', '.join(TASKS)}")
    if args.episodes < 1 or args.seeds < 1:
        exit_with_error(parser, f"--episodes and --seeds must be at least 1, got {args.episodes} and {args.seeds}")
    rows = []
    try:
        for task in args.env:
            returns = untrained_returns(task, args.episodes, args.seeds)
            rows.append(
                {
                    "task": task,
                    "random": float(returns.mean()),
                    "std": float(returns.std()),
                    "seeds": args.seeds,
                    "episodes": args.episodes,
                }
            )
            print(f"{task}: {returns.mean():.2f} +- {returns.std():.2f} over {returns.size} episodes", flush=True)
    except UserError as error:
        exit_with_error(parser, error)
    write_random_scores(pathlib.Path(args.out), with_new_scores(pathlib.Path(args.out), rows))
    print(f"written to {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
