"""pi_jax: PPO with Proportional-Integral (LSTM + MLP + linear) policies on MJX, in JAX.

Axis convention, written once: time-major rollout data is [T, N, ...] (T steps,
N environments of one seed); when several seeds train together the seed axis
leads, [S, ...]. Functions inside the compiled program are written for one seed
and vmapped over S.
"""

import os as _os

# XLA's CPU runtime can wedge (all worker threads idle, the program never
# finishes) on some vmapped graphs, e.g. initialising 5 seeds of the `pi` policy
# with jax 0.10.2. Its concurrency-optimised scheduler is what exposes it here;
# turning it off avoids the hang. XLA reads the flags when the CPU backend
# starts, so this must run before the first computation.
_XLA_WORKAROUND = "--xla_cpu_enable_concurrency_optimized_scheduler=false"
if "xla_cpu_enable_concurrency_optimized_scheduler" not in _os.environ.get("XLA_FLAGS", ""):
    _os.environ["XLA_FLAGS"] = (_os.environ.get("XLA_FLAGS", "") + " " + _XLA_WORKAROUND).strip()

__version__ = "0.1.0"


def __getattr__(name):
    # `pi_jax.load_policy` without importing jax for `import pi_jax` alone (the CLI
    # checks its input before jax is imported).
    if name == "load_policy":
        from pi_jax.policy import load_policy

        return load_policy
    raise AttributeError(f"module 'pi_jax' has no attribute {name!r}")
