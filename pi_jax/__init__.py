"""pi_jax: PPO with Proportional-Integral (LSTM + MLP + linear) policies on MuJoCo tasks, in JAX.

Axis convention, written once: time-major rollout data is [T, N, ...] (T steps,
N environments of one seed); when several seeds train together the seed axis
leads, [S, ...]. Functions inside the compiled program are written for one seed
and vmapped over S.

Importing pi_jax, or any of its modules, changes nothing in the process: no environment
variable, no file descriptor, no child process. The command lines (`train.py`,
`python -m pi_jax.<command>`, a sweep's jobs) call `setup()` first; a notebook or a script
that wants the same process calls it before its first jax computation:

    import pi_jax
    pi_jax.setup()
"""

import os as _os
import sys as _sys

__version__ = "0.1.0"

XLA_DEFAULTS = {"xla_cpu_enable_concurrency_optimized_scheduler": "false"}
"""The XLA flags `setup()` adds beside the device count: XLA's concurrency-optimised scheduler
off, as every committed result and benchmark was compiled (on the locked jaxlib it costs nothing
measurable either way, docs/performance.md; the deadlock it once dodged is fixed there,
docs/xla-hangs.md)."""


def usable_cores() -> int:
    """The CPU cores this process may run on."""
    return len(_os.sched_getaffinity(0)) if hasattr(_os, "sched_getaffinity") else (_os.cpu_count() or 1)


def xla_flags(flags: str, cores: int) -> str:
    """`flags` (the user's XLA_FLAGS) with pi_jax's flags appended: XLA_DEFAULTS and one CPU
    device per core. A flag the user set already is kept as the user set it."""
    for name, value in {**XLA_DEFAULTS, "xla_force_host_platform_device_count": str(cores)}.items():
        if name not in flags:
            flags = f"{flags} --{name}={value}".strip()
    return flags


def setup(stderr_filter: bool = True) -> None:
    """Sets this process up as pi_jax's commands run; calling it again changes nothing.

    - `XLA_FLAGS` as `xla_flags` gives them: one CPU device per core, so that a run's seeds
      train on every core (pi_jax.run.devices); `XLA_FLAGS=--xla_force_host_platform_device_count=1`
      keeps a run on one core. XLA reads them when its CPU backend starts, so this must run
      before the first jax computation (a warning says when it ran too late).
    - `MUJOCO_GL=egl` where it is unset and there is no display: MuJoCo picks its OpenGL backend
      when it is first imported, and EGL renders offscreen (pi_jax.render) where GLFW, its
      default, needs a display.
    - with `stderr_filter`, fd 2 through `pi_jax.console.stderr_filter`, which drops one
      harmless XLA log line (`PI_JAX_STDERR_FILTER=0` turns that off).
    """
    bridge = _sys.modules.get("jax._src.xla_bridge")
    flags = _os.environ.get("XLA_FLAGS", "")
    wanted = xla_flags(flags, usable_cores())
    if getattr(bridge, "_backends", None) and wanted != flags:
        import warnings

        warnings.warn(
            "pi_jax.setup() ran after jax started its backend, so its XLA flags apply only to a new "
            "process: call it before the first jax computation",
            stacklevel=2,
        )
    _os.environ["XLA_FLAGS"] = wanted
    if "MUJOCO_GL" not in _os.environ and not _os.environ.get("DISPLAY"):
        _os.environ["MUJOCO_GL"] = "egl"
    if stderr_filter:
        from pi_jax.console import stderr_filter as _filter

        _filter.install()


def __getattr__(name):
    # `pi_jax.load_policy` without importing jax for `import pi_jax` alone (the CLI
    # checks its input before jax is imported).
    if name == "load_policy":
        from pi_jax.evaluation.policy import load_policy

        return load_policy
    raise AttributeError(f"module 'pi_jax' has no attribute {name!r}")
