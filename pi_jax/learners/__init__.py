"""The learners: how a policy is trained from its rollouts, inside one compiled program.

`acting` (one acting step, shared with evaluation), `onpolicy/` (what PPO and ACKTR share: the
rollout, GAE, the Gaussian, the program of updates of all seeds), `ppo/` and `acktr/` (each
learner's loss and update). May import: pi_jax.tasks, pi_jax.models, and the shared modules
(pi_jax.config, pi_jax.errors, pi_jax.console).
"""
