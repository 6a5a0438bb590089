"""The process as pi_jax's commands run it: XLA's CPU flags (one device per core), MuJoCo's GL
backend, the stderr filter (`setup`), and the cores this process may use (`usable_cores`).

Below every other module of the package, which may import it (`pi_jax.tasks.c_physics` sizes
its threads by the usable cores); `pi_jax.setup` is this module's `setup`. Importing it changes
nothing in the process.
"""

import os
import sys

XLA_DEFAULTS = {"xla_cpu_enable_concurrency_optimized_scheduler": "false"}
"""The XLA flags `setup()` adds beside the device count: XLA's concurrency-optimised scheduler
off, as every committed result and benchmark was compiled (on the locked jaxlib it costs nothing
measurable either way, docs/performance.md; the deadlock it once dodged is fixed there,
docs/xla-hangs.md)."""


def usable_cores() -> int:
    """The CPU cores this process may run on."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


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
    bridge = sys.modules.get("jax._src.xla_bridge")
    flags = os.environ.get("XLA_FLAGS", "")
    wanted = xla_flags(flags, usable_cores())
    if getattr(bridge, "_backends", None) and wanted != flags:
        import warnings

        warnings.warn(
            "pi_jax.setup() ran after jax started its backend, so its XLA flags apply only to a new "
            "process: call it before the first jax computation",
            stacklevel=2,
        )
    os.environ["XLA_FLAGS"] = wanted
    if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
        os.environ["MUJOCO_GL"] = "egl"
    if stderr_filter:
        from pi_jax.console import stderr_filter as _filter

        _filter.install()
