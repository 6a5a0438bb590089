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

from pi_jax.process import XLA_DEFAULTS, setup, usable_cores, xla_flags  # noqa: F401  (pi_jax.setup())

__version__ = "0.1.0"


def __getattr__(name):
    # `pi_jax.load_policy` without importing jax for `import pi_jax` alone (the CLI
    # checks its input before jax is imported).
    if name == "load_policy":
        from pi_jax.evaluation.policy import load_policy

        return load_policy
    raise AttributeError(f"module 'pi_jax' has no attribute {name!r}")
