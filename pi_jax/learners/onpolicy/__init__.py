"""What PPO and ACKTR share: acting (rollout), GAE, the Gaussian, and the compiled program of
updates with its reward and observation normalisation. Learners: pi_jax.learners.ppo, pi_jax.learners.acktr.

Axis convention, everywhere in pi_jax: time-major data is [T, N, ...] (T rollout steps, N
environments of one seed); the seed axis S, when present, leads: [S, ...]. Functions here are
written for ONE seed; the trainer vmaps them.
"""
