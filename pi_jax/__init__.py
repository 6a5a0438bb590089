"""pi_jax: PPO with Proportional-Integral (LSTM + MLP + linear) policies on MJX, in JAX.

Axis convention, written once: time-major rollout data is [T, N, ...] (T steps,
N environments of one seed); when several seeds train together the seed axis
leads, [S, ...]. Functions inside the compiled program are written for one seed
and vmapped over S.
"""

import os as _os


def _add_xla_flag(name: str, value: str) -> None:
    """Appends --name=value to XLA_FLAGS unless the user's XLA_FLAGS already set `name`."""
    flags = _os.environ.get("XLA_FLAGS", "")
    if name not in flags:
        _os.environ["XLA_FLAGS"] = f"{flags} --{name}={value}".strip()


# XLA reads these flags when its CPU backend starts, so they are set at import,
# before the first computation. A value the user put in XLA_FLAGS is kept.
#
# XLA's concurrency-optimised scheduler off, as every committed result and benchmark was
# compiled. On the locked jaxlib it costs nothing measurable either way (the hopper `pi`
# trainer: 9,294 env steps/s off, 8,931 on; docs/performance.md); the deadlock it once
# dodged is fixed there (docs/xla-hangs.md).
_add_xla_flag("xla_cpu_enable_concurrency_optimized_scheduler", "false")
if "MUJOCO_GL" not in _os.environ and not _os.environ.get("DISPLAY"):
    # MuJoCo picks its OpenGL backend once, when it is first imported (brax imports it): EGL
    # renders offscreen without a display (pi_jax.render); its default, GLFW, needs one.
    _os.environ["MUJOCO_GL"] = "egl"


# One CPU device per core, so that the seeds train on all cores (pi_jax.run.devices).
# XLA_FLAGS=--xla_force_host_platform_device_count=1 keeps everything on one core.
def usable_cores() -> int:
    """The CPU cores this process may run on."""
    return len(_os.sched_getaffinity(0)) if hasattr(_os, "sched_getaffinity") else (_os.cpu_count() or 1)


_add_xla_flag("xla_force_host_platform_device_count", str(usable_cores()))

__version__ = "0.1.0"


def __getattr__(name):
    # `pi_jax.load_policy` without importing jax for `import pi_jax` alone (the CLI
    # checks its input before jax is imported).
    if name == "load_policy":
        from pi_jax.evaluation.policy import load_policy

        return load_policy
    raise AttributeError(f"module 'pi_jax' has no attribute {name!r}")
