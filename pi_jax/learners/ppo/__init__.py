"""PPO's learner: its loss (`losses`) and its update (`trainer.PPOTrainer`), on the shared
on-policy program of pi_jax.learners.onpolicy."""
