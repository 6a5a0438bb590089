"""ACKTR's learner: K-FAC as an optax transformation (`kfac`), the blocks and Fisher statistics
of our networks (`curvature`), and the update (`trainer.ACKTRTrainer`), on the shared on-policy
program of pi_jax.learners.onpolicy."""
