"""The tasks: the environments a policy acts in, inside the compiled program.

`envs.Env` wraps brax's MJX tasks with the time limit and the auto-reset; `physics_check` compares
MJX at a solver setting with C MuJoCo. May import: pi_jax.config, pi_jax.errors, pi_jax.console.
"""
