"""Task names to brax environments: Gymnasium's tasks, brax's, and the user's own.

A task of your own trains like the built-in ones once it has a name:

    import pi_jax.tasks

    pi_jax.tasks.register("Reach-v0", lambda: MyReach())   # a brax Env, e.g. a MujocoTask

then `Config(env="Reach-v0")` in the same process, or, from the command line,
`python train.py --env my_tasks:Reach-v0`, which imports `my_tasks` (that calls `register`).
"""

from __future__ import annotations

import warnings
from collections.abc import Callable

from pi_jax.config import BRAX_TASKS, GYMNASIUM_TASKS, USER_TASKS, ConfigError


def register(name: str, make: Callable[[], object]) -> None:
    """Makes `name` a task: `make()` returns its brax `Env` (`pi_jax.tasks.MujocoTask` or any
    brax environment with `reset`, `step` and an `mjx`, `generalized` or `positional` `sys`)."""
    if name in GYMNASIUM_TASKS or name in BRAX_TASKS:
        raise ConfigError(f"cannot register task {name!r}: pi_jax has a task of that name")
    USER_TASKS[name] = make


def make_task(name: str, backend: str):
    """The brax environment of task `name` (a canonical name, as `Config.env` holds it)."""
    if name in GYMNASIUM_TASKS:
        from pi_jax.tasks.gymnasium_v5 import TASKS

        return TASKS[name]()
    if name in BRAX_TASKS:
        from brax import envs as brax_envs

        with warnings.catch_warnings():  # brax's notice that it is no longer maintained
            warnings.simplefilter("ignore", UserWarning)
            return brax_envs.get_environment(name.removeprefix("brax-"), backend=backend)
    registered = name if name in USER_TASKS else name.partition(":")[2]
    if registered in USER_TASKS:
        return USER_TASKS[registered]()
    raise ConfigError(f"unknown env {name!r}")
