"""Recurrent PPO as pure functions: rollout, GAE, loss and the compiled update.

Axis convention, everywhere in pi_jax: time-major data is [T, N, ...] (T rollout
steps, N environments of one seed); the seed axis S, when present, leads:
[S, ...]. Functions here are written for ONE seed; the trainer vmaps them.
"""
