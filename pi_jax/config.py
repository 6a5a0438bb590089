"""The one config type of pi_jax: a frozen, documented dataclass loaded from YAML.

A run is described entirely by a `Config`. Presets live in `configs/*.yaml`; the
CLI starts from one preset, applies its own flags and `--set key=value`
overrides, and validates the result once, before anything is compiled.
"""

from __future__ import annotations

import dataclasses
import importlib
import os
import pathlib
import sys
import types
import typing
from collections.abc import Mapping
from typing import Any

import yaml

from pi_jax.errors import UserError, first_line


def config_dir(package: pathlib.Path) -> pathlib.Path:
    """Where the presets and sweep files are: `configs/` inside the package where it was installed
    from a wheel (which carries them there: pyproject.toml's force-include), else the checkout's
    top-level `configs/`, the one place they are edited."""
    installed = package / "configs"
    return installed if installed.is_dir() else package.parent / "configs"


CONFIG_DIR = config_dir(pathlib.Path(__file__).resolve().parent)
DATA_DIR = pathlib.Path(__file__).resolve().parent / "data"
"""The data files the package ships: the paper's Table 1, the random-policy scores."""

GYMNASIUM_TASKS = ("Hopper-v5", "Walker2d-v5", "HalfCheetah-v5", "Ant-v5", "Humanoid-v5", "Reacher-v5", "Swimmer-v5")
"""The paper's seven tasks as Gymnasium v5 defines them, in MJX (pi_jax.tasks.gymnasium_v5), under
Gymnasium's ids. `hopper`, `hopper-v5` and the like name them too (`canonical_task`)."""
BRAX_TASKS = tuple(
    f"brax-{name}"
    for name in (
        "ant",
        "halfcheetah",
        "hopper",
        "humanoid",
        "reacher",
        "swimmer",
        "walker2d",
        "inverted_pendulum",
        "inverted_double_pendulum",
    )
)
"""brax's own versions of the tasks (other models, rewards, resets and time limits than Gymnasium's)."""
TASKS = GYMNASIUM_TASKS + BRAX_TASKS
PAPER_TASKS = ("hopper", "walker2d", "halfcheetah", "ant", "humanoid", "reacher", "swimmer")
"""The seven tasks of the paper's Table 1 by the paper's names, its main ones first: the row order of reports."""
USER_TASKS: dict[str, Any] = {}
"""Tasks registered by name with `pi_jax.tasks.register` (name -> a function making a brax Env)."""
POLICIES = ("pi", "mlp", "scn", "linear", "nonlinear", "lstm")
ALGORITHMS = ("ppo", "acktr")
"""`ppo` (pi_jax.learners.ppo: clipped surrogate, Adam, epochs of minibatches) or `acktr` (pi_jax.learners.acktr:
one K-FAC natural-gradient step per rollout, in a trust region)."""
ALGORITHM_PRESETS = {"ppo": "paper", "acktr": "acktr"}
"""Each learner's own preset (configs/NAME.yaml): what `train.py --algo` starts from without
--config, and what a report's labels count as that learner's defaults."""
VALUE_FITS = ("joint", "separate")
"""ACKTR's two ways of training the value network (`Config.value_fit`)."""
POLICY_BRANCHES: dict[str, tuple[str, ...]] = {
    "pi": ("linear", "nonlinear", "lstm"),
    "mlp": ("mlp",),
    "scn": ("linear", "scn_nonlinear"),
    "linear": ("linear",),
    "nonlinear": ("nonlinear",),
    "lstm": ("lstm",),
}
"""Which branches each `--policy` sums. `pi` is the paper's PI controller."""
BRANCH_KEYS: dict[str, tuple[str, ...]] = {
    "lstm_hidden_size": ("lstm",),
    "lstm_layers": ("lstm",),
    "lstm_head_size": ("lstm",),
    "lstm_learning_rate_scale": ("lstm",),
    "nonlinear_hidden_sizes": ("nonlinear",),
    "mlp_hidden_sizes": ("mlp", "scn_nonlinear"),
}
"""The keys that shape some branches only (`Config`): a policy that sums none of them trains the
same whatever their value."""


def key_shapes(key: str, policy: str) -> bool:
    """Whether `key` can change how `policy` trains: every key can, but a branch's own keys
    (`BRANCH_KEYS`) only where the policy sums that branch (`lstm_layers` does nothing to `mlp`)."""
    return key not in BRANCH_KEYS or any(branch in POLICY_BRANCHES[policy] for branch in BRANCH_KEYS[key])


BRANCH_CHOICES = ("all", *POLICY_BRANCHES["pi"])
"""What `--branch` accepts (evaluate, render): the whole policy, or one branch of a `pi` policy alone."""
GENERALIZED_ONLY = frozenset({"brax-swimmer"})
"""Tasks that brax implements for the `generalized` backend only."""


def canonical_task(name: str) -> str:
    """The task a name means, as configs record it: a Gymnasium id (`Hopper-v5`) for the paper's
    names in any case (`hopper`, `hopper-v5`), `brax-hopper` for brax's; registered tasks as
    registered. Unknown names are returned as given (`validated` rejects them)."""
    if name in TASKS or name in USER_TASKS:
        return name
    folded = name.lower()
    for task in TASKS:
        if folded in (task.lower(), task.lower().removesuffix("-v5")):
            return task
    return name


def paper_task(env: str) -> str:
    """The paper's name of a task (`Hopper-v5` and `brax-hopper` are both its `hopper`): the key
    of the paper's numbers. Other tasks keep their own name."""
    short = env.removeprefix("brax-").removesuffix("-v5").lower()
    return short if short in PAPER_TASKS else env


def is_brax_task(env: str) -> bool:
    return env in BRAX_TASKS


def task_backend(task: str, backend: str) -> str:
    """The backend a task actually runs on: Gymnasium's tasks run on MJX, brax's swimmer on
    `generalized` only."""
    if task in GENERALIZED_ONLY:
        return "generalized"
    return backend if is_brax_task(task) else "mjx"


def default_physics() -> str:
    """The physics a MuJoCo task runs on where the config names none: C MuJoCo (`mujoco`) on a CPU,
    where it steps the paper's tasks 3-9x faster than MJX (docs/performance.md), when a C++
    compiler can build its library; MJX on an accelerator, and on a CPU without a compiler."""
    import jax

    from pi_jax import native

    return "mujoco" if jax.default_backend() == "cpu" and native.compiler() is not None else "mjx"


def task_physics(task: str, physics: str | None) -> str | None:
    """The physics a task runs on: for Gymnasium's tasks the config's, else `default_physics()`;
    None for brax's tasks (brax's own pipeline, `backend`). A registered task's is decided where it
    is built (`pi_jax.tasks.envs.Env`), since only its object says whether it is a MuJoCo task."""
    if is_brax_task(task) or (physics is None and task not in GYMNASIUM_TASKS):
        return physics
    return default_physics() if physics is None else physics


def as_run(config: Config) -> Config:
    """The config as it will actually run and as its run directory records it."""
    return config.replace(
        backend=task_backend(config.env, config.backend), physics=task_physics(config.env, config.physics)
    )


LEGACY_TASK_NAMES = {task.removeprefix("brax-"): task for task in BRAX_TASKS}
"""What a saved run's bare task name meant: before pi_jax had Gymnasium's tasks, `hopper` was brax's."""


BACKENDS = ("mjx", "generalized", "positional")
PHYSICS = ("mujoco", "mjx")
"""What steps a MuJoCo task (Gymnasium's, or a registered `MujocoTask`): C MuJoCo's batch API
inside the compiled program (`pi_jax.tasks.c_physics`), or MJX."""
ROLLOUT_BATCHING = ("map", "vmap")


class ConfigError(UserError, ValueError):
    """A config (or a command line, a preset, a sweep file) that cannot describe a run."""


@dataclasses.dataclass(frozen=True)
class Config:
    """Everything that defines a training run. Sizes are per seed.

    One update collects `num_envs * rollout_length` transitions per seed, then
    runs `num_epochs` epochs of `num_minibatches` minibatches over them; each
    minibatch holds `num_envs // num_minibatches` whole environment sequences.
    """

    # --- task and policy
    env: str = "Hopper-v5"
    """Task: one of `TASKS` (the paper's names, like `hopper`, mean Gymnasium's: `canonical_task`),
    or a name registered with `pi_jax.tasks.register`, or `module:name` (importing `module`
    registers `name`)."""
    policy: str = "pi"
    """Policy network, one of `POLICIES`."""
    algorithm: str = "ppo"
    """The learner, one of `ALGORITHMS`; acting, GAE and normalisation are the same for both."""
    seeds: int = 5
    """Number of seeds; seeds `first_seed`..`first_seed + seeds - 1` are trained together, vmapped."""
    first_seed: int = 1
    """The first seed's number (seed s starts from PRNGKey(s)). Seeds 3-4 of a 5-seed cell, trained
    apart (`first_seed: 3`, `seeds: 2`), are the same seeds as in the 5-seed run, to float rounding;
    `python -m pi_jax.merge` joins such runs into one run directory."""
    backend: str = "mjx"
    """brax's physics backend for brax's tasks, one of `BACKENDS` (brax-swimmer runs on `generalized`
    only); Gymnasium's tasks run on `physics`."""
    physics: str | None = None
    """What steps a MuJoCo task, one of `PHYSICS`: `mujoco` (C MuJoCo, exactly Gymnasium's physics)
    or `mjx`; unset (null): `default_physics()`, C MuJoCo on a CPU, MJX on an accelerator. A run
    records the one it used. Not for brax's tasks, which run on `backend`."""
    physics_threads: int | None = None
    """Threads of C MuJoCo's batch (each of the program's devices steps its own environments with
    this many); unset (null): the CPU's cores shared among the devices. The physics is bit for bit
    the same at any count, so a run may resume with another."""
    episode_length: int | None = None
    """Steps before a time-limit truncation; unset (null): the task's own (Gymnasium's: 1000 steps,
    50 for Reacher-v5; brax's: 1000)."""
    max_ls_iterations: int = 8
    """Cap on MJX's solver line-search iterations (`opt.ls_iterations`; MuJoCo's default is 50,
    which hopper, walker2d and most tasks keep; brax already sets ant and humanoid to 4).
    Under vmap MJX runs every iteration for every env, converged or not; 8 gives the same
    physics as 50 on every task here (`python -m pi_jax.physics_check`). `mjx` backend only."""

    # --- budget and batch layout
    total_steps: int = 2_000_000
    """Env steps per seed; rounded up to a whole number of updates."""
    num_envs: int = 32
    """Parallel environments per seed."""
    rollout_length: int = 64
    """Steps per environment per update (also the BPTT length)."""
    num_epochs: int = 10
    """Passes over each rollout."""
    num_minibatches: int = 32
    """Minibatches per epoch; must divide `num_envs`."""
    rollout_batching: str = "map"
    """How the seeds act: `map` (one seed after another with `lax.map`, so the physics batch
    is `num_envs`; fastest on a CPU) or `vmap` (one physics batch of seeds x envs; for a
    GPU). Learning always vmaps the seeds. Both compute the same thing."""
    updates_per_chunk: int = 4
    """Updates per compiled call; the host logs and shows progress between calls."""
    checkpoint_every: int = 20
    """Save a checkpoint every this many updates (at the next chunk end), and at the end."""
    keep_checkpoints: int = 3
    """How many of the newest checkpoints to keep."""

    # --- PPO
    learning_rate: float = 3e-4
    adam_eps: float = 1e-8
    anneal_learning_rate: bool = True
    """Decay the learning rate linearly to 0 over the run."""
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip_epsilon: float = 0.2
    clip_value_loss: bool = True
    """Clip the value update like the surrogate (OpenAI Baselines PPO2)."""
    entropy_coef: float = 0.0
    value_coef: float = 0.5
    max_grad_norm: float = 0.5
    target_kl: float | None = None
    """PPO: if set, an update takes no more gradient steps from the first minibatch whose KL from the
    rollout's policy (`approx_kl`, measured before the step) exceeds 1.5 x this, as Stable-Baselines3's
    `target_kl`. A protocol setting: it applies to every policy alike. None: every step is taken."""
    lstm_learning_rate_scale: float = 1.0
    """PPO: the step size of the recurrent branch (the LSTM with its head, in `pi` and `lstm`) as a
    multiple of learning_rate. Part of the PI policy: a policy without that branch is unaffected."""
    normalize_advantages: bool = True
    """Standardise advantages per minibatch."""
    normalize_observations: bool = True
    """Running mean/std normalisation of observations, clipped to +-10."""
    normalize_rewards: bool = True
    """Divide rewards by the running std of the discounted return (VecNormalize)."""
    reward_scale: float = 1.0
    """Constant factor on rewards, applied before normalisation."""

    # --- ACKTR (algorithm: acktr; learning_rate, anneal_learning_rate, gamma, gae_lambda,
    # value_coef, entropy_coef and normalize_advantages apply to it too)
    kfac_momentum: float = 0.9
    """Momentum of the natural-gradient step."""
    kfac_kl_clip: float = 0.001
    """Trust region: the step is scaled so that lr^2 g . F^-1 g stays under this."""
    kfac_damping: float = 0.01
    """Added to the Kronecker factors' eigenvalue products before inverting."""
    kfac_stats_decay: float = 0.99
    """Running average of the Kronecker factors: new = decay * old + (1 - decay) * batch."""
    kfac_inverse_every: int = 1
    """Refresh the factors' eigendecompositions every this many updates."""
    kfac_desired_kl: float | None = None
    """If set, the step size adapts to this KL per update, as Baselines' original continuous-control
    ACKTR (acktr_cont.py, 0.002): starting at learning_rate, it is divided by 1.5 after an update
    whose KL exceeds twice this and multiplied by 1.5 after one below half, kept in [1e-8, 1].
    None: learning_rate as given (annealed or not)."""
    value_fit: str = "joint"
    """How ACKTR trains the value network: `joint`, one K-FAC step on the policy loss plus
    value_coef times the value loss (Baselines' refactored ACKTR), or `separate`, the value
    network stepped by a K-FAC of its own, value_fit_steps times per rollout on the squared error
    to the returns, as the value function of Baselines' original continuous-control ACKTR."""
    value_fit_steps: int = 25
    """`value_fit: separate`: K-FAC steps of the value network per rollout."""
    value_learning_rate: float = 1e-3
    """`value_fit: separate`: the value K-FAC's learning rate (constant)."""
    value_kfac_kl_clip: float = 0.3
    """`value_fit: separate`: the value K-FAC's trust region (as kfac_kl_clip)."""
    value_kfac_damping: float = 0.1
    """`value_fit: separate`: the value K-FAC's damping (as kfac_damping)."""
    value_kfac_stats_decay: float = 0.95
    """`value_fit: separate`: the value K-FAC's running average of its factors (as kfac_stats_decay)."""

    # --- networks
    lstm_hidden_size: int = 64
    lstm_layers: int = 1
    lstm_head_size: int = 64
    """Width of the dense layer between the LSTM and the action output."""
    nonlinear_hidden_sizes: tuple[int, ...] = (16, 16)
    """The PI policy's nonlinear branch ("MLP-16")."""
    mlp_hidden_sizes: tuple[int, ...] = (64, 64)
    """The `mlp` policy and the nonlinear part of `scn`."""
    value_hidden_sizes: tuple[int, ...] = (64, 64)
    """The value network (every policy): hidden layers, then one output."""
    init_log_std: float = 0.0
    """Initial log standard deviation of the Gaussian policy."""

    # ------------------------------------------------------------ derived
    @property
    def steps_per_update(self) -> int:
        """Transitions per update, per seed."""
        return self.num_envs * self.rollout_length

    @property
    def num_updates(self) -> int:
        return -(-self.total_steps // self.steps_per_update)

    @property
    def env_steps_per_seed(self) -> int:
        """Steps actually taken per seed (total_steps rounded up)."""
        return self.num_updates * self.steps_per_update

    @property
    def seed_numbers(self) -> list[int]:
        """The seeds this run trains, in the order of the state's seed axis [S]."""
        return list(range(self.first_seed, self.first_seed + self.seeds))

    def seed_index(self, seed: int) -> int:
        """Where `seed` sits on the state's seed axis; ConfigError if the run does not train it."""
        if seed not in self.seed_numbers:
            last = self.seed_numbers[-1]
            raise ConfigError(f"seed {seed} is not in this run; it has seeds {self.first_seed} to {last}")
        return seed - self.first_seed

    @property
    def envs_per_minibatch(self) -> int:
        return self.num_envs // self.num_minibatches

    def replace(self, **changes: Any) -> Config:
        return validated(dataclasses.replace(self, **changes))

    def to_dict(self) -> dict[str, Any]:
        return {
            f.name: list(v) if isinstance(v, tuple) else v
            for f in dataclasses.fields(self)
            for v in [getattr(self, f.name)]
        }


FIELDS = {f.name: f for f in dataclasses.fields(Config)}
_HINTS = typing.get_type_hints(Config)


def _coerce(name: str, value: Any) -> Any:
    """Checks and converts one value to the type of field `name`."""
    hint = _HINTS[name]
    if typing.get_origin(hint) is types.UnionType:  # `int | None`
        if value is None:
            return None
        hint = next(h for h in typing.get_args(hint) if h is not type(None))
    if hint in (int, float) and isinstance(value, str):
        value = _number(value)  # YAML 1.1 reads `1e-3` (no dot) as a string
    if hint is bool:
        if isinstance(value, bool):
            return value
    elif hint is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
        if isinstance(value, float) and value.is_integer():
            return int(value)
    elif hint is float:
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return float(value)
    elif hint is str:
        if isinstance(value, str):
            return value
    elif typing.get_origin(hint) is tuple:
        if isinstance(value, int) and not isinstance(value, bool):
            value = [value]
        if isinstance(value, (list, tuple)) and all(isinstance(v, int) and not isinstance(v, bool) for v in value):
            return tuple(value)
    raise ConfigError(f"config key {name!r} expects {_type_name(hint)}, got {value!r}")


def _number(text: str) -> Any:
    try:
        return float(text)
    except ValueError:
        return text


def _type_name(hint: Any) -> str:
    if typing.get_origin(hint) is types.UnionType:
        return " or ".join(_type_name(h) for h in typing.get_args(hint))
    if hint is type(None):
        return "null"
    return "a list of ints" if typing.get_origin(hint) is tuple else hint.__name__


def from_dict(values: Mapping[str, Any], base: Config | None = None) -> Config:
    """Builds a validated Config from `base` (default: field defaults) and `values`."""
    unknown = sorted(set(values) - set(FIELDS))
    if unknown:
        raise ConfigError(f"unknown config key {unknown[0]!r}; valid keys: {', '.join(FIELDS)}")
    changes = {k: _coerce(k, v) for k, v in values.items()}
    return validated(dataclasses.replace(base or Config(), **changes))


def load(path: str | pathlib.Path, base: Config | None = None) -> Config:
    """Loads a YAML config file (a mapping of field names to values, `read_preset`) over `base`."""
    return from_dict(read_preset(path), base)


BASE_KEY = "base"
"""The key by which a preset names the preset it changes (`read_preset`)."""


def read_preset(path: str | pathlib.Path, _seen: tuple[pathlib.Path, ...] = ()) -> dict[str, Any]:
    """The values of a config file, with those of the preset it names as `base` (a preset's name,
    or a file; itself possibly with a base) under its own: `balanced.yaml` holds `base: paper`
    and the one value it changes. ConfigError (one line) for a base that cannot be read or a
    chain of bases that comes back to a file it started from."""
    file = preset_file(path)
    if file.resolve() in (p.resolve() for p in _seen):
        chain = " -> ".join(p.name for p in (*_seen, file))
        raise ConfigError(f"config file {str(_seen[0])!r}: its bases run in a circle ({chain})")
    values = read_mapping(file)
    parent = values.pop(BASE_KEY, None)
    if parent is None:
        return values
    if not isinstance(parent, str) or not parent:
        raise ConfigError(f"config file {str(file)!r}: {BASE_KEY} must name a preset or a config file, got {parent!r}")
    beside = file.parent / parent
    try:
        inherited = read_preset(beside if beside.is_file() else parent, (*_seen, file))
    except ConfigError as error:
        if _seen:  # a base further down: its own message names it
            raise
        raise ConfigError(f"config file {str(file)!r}, {BASE_KEY} {parent!r}: {error}") from None
    return {**inherited, **values}


def preset_file(path: str | pathlib.Path) -> pathlib.Path:
    """The file a config name or path means: the path itself, or configs/NAME.yaml for a preset's
    name; ConfigError if neither exists."""
    path = pathlib.Path(path)
    if path.is_file():
        return path
    candidate = CONFIG_DIR / f"{path}.yaml"
    if candidate.is_file() and path.suffix == "":
        return candidate
    raise ConfigError(f"cannot read config file {str(path)!r}: no such file")


def load_saved(path: str | pathlib.Path) -> Config:
    """Loads the config a run directory saved (`from_saved`)."""
    return from_saved(read_mapping(path))


def from_saved(values: Mapping[str, Any]) -> Config:
    """The config a run recorded (its config.yaml, a checkpoint's): a bare task name there
    (`hopper`) is from before pi_jax had Gymnasium's tasks, and means brax's (`brax-hopper`); a
    Gymnasium task without `physics` is from before C MuJoCo ran them, and ran on MJX."""
    env = values.get("env")
    if isinstance(env, str) and env in LEGACY_TASK_NAMES:
        values = {**values, "env": LEGACY_TASK_NAMES[env]}
    if canonical_task(str(values.get("env", Config.env))) in GYMNASIUM_TASKS and "physics" not in values:
        values = {**values, "physics": "mjx"}
    return from_dict(values)


def read_mapping(path: str | pathlib.Path) -> dict[str, Any]:
    """The mapping a YAML config file holds (a preset's name finds configs/NAME.yaml)."""
    path = preset_file(path)
    try:
        values = yaml.safe_load(path.read_text())
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as error:
        raise ConfigError(f"cannot read config file {str(path)!r}: {first_line(error)}") from None
    if values is None:
        values = {}
    if not isinstance(values, dict):
        raise ConfigError(f"config file {str(path)!r} must hold a mapping of keys to values")
    return values


def step_count(text: str, flag: str = "--steps") -> int:
    """A whole number of env steps as people write it: "2000000", "2_000_000", "2e6", "2.5e3";
    ConfigError naming `flag` otherwise."""
    try:
        return int(text)  # also reads "2_000_000"
    except ValueError:
        pass
    try:
        value = float(text)
    except ValueError:
        value = None
    if value is None or not value.is_integer():
        raise ConfigError(f"{flag} expects a whole number of env steps (2000000, 2_000_000 or 2e6), got {text!r}")
    return int(value)


def parse_override(text: str) -> tuple[str, Any]:
    """Parses one `key=value` override; the value is read as YAML (`3e-4`, `[64, 64]`)."""
    key, sep, raw = text.partition("=")
    key = key.strip()
    if not sep or not key:
        raise ConfigError(f"--set expects key=value, got {text!r}")
    if key not in FIELDS:
        raise ConfigError(f"unknown config key {key!r}; valid keys: {', '.join(FIELDS)}")
    try:
        value = yaml.safe_load(raw)
    except yaml.YAMLError:
        raise ConfigError(f"cannot parse the value of --set {text!r}") from None
    return key, value


def _check(condition: bool, message: str) -> None:
    if not condition:
        raise ConfigError(message)


def import_from_working_folder(module: str):
    """Imports the user's task `module`, looking in the working folder too, where every command
    finds it: `python -m ...` puts that folder on sys.path, `python path/to/train.py` only the
    script's own. The folder goes last, so that it shadows no installed package."""
    folder = os.getcwd()
    if folder not in sys.path and "" not in sys.path:
        sys.path.append(folder)
    return importlib.import_module(module)


def _check_task(env: str) -> None:
    """ConfigError unless `env` names a task: built in, registered, or `module:name` whose module
    registers `name` when imported."""
    if env in TASKS or env in USER_TASKS:
        return
    module, sep, name = env.partition(":")
    if sep and module and name:
        try:
            import_from_working_folder(module)
        except Exception as error:  # the user's module: any error it raises is the message
            raise ConfigError(f"env {env!r}: cannot import {module!r}: {first_line(error)}") from None
        _check(
            env in USER_TASKS or name in USER_TASKS,
            f"env {env!r}: importing {module!r} registered no task {name!r} (pi_jax.tasks.register)",
        )
        return
    raise ConfigError(f"unknown env {env!r}; valid envs: {', '.join(TASKS)} (or the paper's names: hopper, ...)")


def validated(config: Config) -> Config:
    """Raises ConfigError (one line) for any config that cannot run; returns it otherwise."""
    c = dataclasses.replace(config, env=canonical_task(config.env))
    _check_task(c.env)
    _check(c.policy in POLICIES, f"unknown policy {c.policy!r}; valid policies: {', '.join(POLICIES)}")
    _check(c.backend in BACKENDS, f"unknown backend {c.backend!r}; valid backends: {', '.join(BACKENDS)}")
    _check(
        c.physics is None or c.physics in PHYSICS,
        f"unknown physics {c.physics!r}; valid: {', '.join(PHYSICS)} (or null: the machine's default)",
    )
    _check(
        c.physics is None or not is_brax_task(c.env),
        f"physics {c.physics!r} is for MuJoCo tasks; {c.env} runs on brax's own pipeline (backend: {c.backend})",
    )
    _check(
        c.physics_threads is None or (isinstance(c.physics_threads, int) and c.physics_threads >= 1),
        f"physics_threads must be a positive integer (or null: the cores shared among the devices), "
        f"got {c.physics_threads!r}",
    )
    _check(c.algorithm in ALGORITHMS, f"unknown algorithm {c.algorithm!r}; valid algorithms: {', '.join(ALGORITHMS)}")
    _check(
        c.rollout_batching in ROLLOUT_BATCHING,
        f"unknown rollout_batching {c.rollout_batching!r}; valid: {', '.join(ROLLOUT_BATCHING)}",
    )
    for name in (
        "seeds",
        "first_seed",
        "total_steps",
        "num_envs",
        "rollout_length",
        "num_epochs",
        "num_minibatches",
        "updates_per_chunk",
        "checkpoint_every",
        "keep_checkpoints",
        "lstm_hidden_size",
        "lstm_layers",
        "lstm_head_size",
        "max_ls_iterations",
        "kfac_inverse_every",
    ):
        _check(getattr(c, name) >= 1, f"{name} must be at least 1, got {getattr(c, name)}")
    _check(
        c.episode_length is None or c.episode_length >= 1,
        f"episode_length must be at least 1 (or null: the task's own), got {c.episode_length}",
    )
    _check(
        c.num_envs % c.num_minibatches == 0,
        f"num_envs ({c.num_envs}) must be divisible by num_minibatches ({c.num_minibatches}): "
        "minibatches hold whole environment sequences",
    )
    for name in ("nonlinear_hidden_sizes", "mlp_hidden_sizes", "value_hidden_sizes"):
        _check(all(s >= 1 for s in getattr(c, name)), f"{name} must hold sizes of at least 1")
    _check(c.learning_rate > 0, f"learning_rate must be positive, got {c.learning_rate}")
    _check(c.adam_eps > 0, f"adam_eps must be positive, got {c.adam_eps}")
    _check(0 <= c.gamma <= 1, f"gamma must be in [0, 1], got {c.gamma}")
    _check(0 <= c.gae_lambda <= 1, f"gae_lambda must be in [0, 1], got {c.gae_lambda}")
    _check(c.clip_epsilon > 0, f"clip_epsilon must be positive, got {c.clip_epsilon}")
    _check(c.max_grad_norm > 0, f"max_grad_norm must be positive, got {c.max_grad_norm}")
    if c.target_kl is not None:
        _check(c.target_kl > 0, f"target_kl must be positive (or null), got {c.target_kl}")
        _check(c.algorithm == "ppo", "target_kl stops PPO's epochs early; it needs algorithm: ppo")
    scale = c.lstm_learning_rate_scale
    _check(scale > 0, f"lstm_learning_rate_scale must be positive, got {scale}")
    _check(
        scale == 1.0 or c.algorithm == "ppo",
        "lstm_learning_rate_scale scales PPO's Adam step for the LSTM branch; it needs algorithm: ppo",
    )
    _check(0 <= c.kfac_momentum < 1, f"kfac_momentum must be in [0, 1), got {c.kfac_momentum}")
    _check(c.kfac_kl_clip > 0, f"kfac_kl_clip must be positive, got {c.kfac_kl_clip}")
    _check(c.kfac_damping > 0, f"kfac_damping must be positive, got {c.kfac_damping}")
    _check(0 <= c.kfac_stats_decay < 1, f"kfac_stats_decay must be in [0, 1), got {c.kfac_stats_decay}")
    if c.kfac_desired_kl is not None:
        _check(c.kfac_desired_kl > 0, f"kfac_desired_kl must be positive (or null), got {c.kfac_desired_kl}")
        _check(c.algorithm == "acktr", "kfac_desired_kl adapts ACKTR's step size; it needs algorithm: acktr")
        _check(
            not c.anneal_learning_rate,
            "kfac_desired_kl adapts the step size from learning_rate; set anneal_learning_rate: false",
        )
    _check(c.value_fit in VALUE_FITS, f"value_fit must be one of {', '.join(VALUE_FITS)}, got {c.value_fit!r}")
    if c.value_fit == "separate":
        _check(c.algorithm == "acktr", "value_fit: separate trains ACKTR's value network; it needs algorithm: acktr")
        _check(c.value_fit_steps >= 1, f"value_fit_steps must be at least 1, got {c.value_fit_steps}")
        _check(c.value_learning_rate > 0, f"value_learning_rate must be positive, got {c.value_learning_rate}")
        _check(c.value_kfac_kl_clip > 0, f"value_kfac_kl_clip must be positive, got {c.value_kfac_kl_clip}")
        _check(c.value_kfac_damping > 0, f"value_kfac_damping must be positive, got {c.value_kfac_damping}")
        _check(
            0 <= c.value_kfac_stats_decay < 1,
            f"value_kfac_stats_decay must be in [0, 1), got {c.value_kfac_stats_decay}",
        )
    _check(c.reward_scale > 0, f"reward_scale must be positive, got {c.reward_scale}")
    for name in ("entropy_coef", "value_coef"):
        _check(getattr(c, name) >= 0, f"{name} must be non-negative, got {getattr(c, name)}")
    return c


RESUMABLE_CHANGES = ("total_steps", "physics_threads")
"""Keys that may differ from a run's saved config when it is resumed."""


def first_conflict(a: Config, b: Config, keys) -> str | None:
    """The first of `keys` (other than RESUMABLE_CHANGES) on which two configs differ."""
    return next((k for k in keys if k not in RESUMABLE_CHANGES and getattr(a, k) != getattr(b, k)), None)
