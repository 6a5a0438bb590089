# Issue 28's first screen: which setting brings PI's PPO updates down to MLP's size on
# Walker2d-v5? 3 seeds x 100 updates (204,800 steps) per cell, the paper preset with a constant
# learning rate (the annealed one is 0.9-1.0 x 3e-4 over these first updates anyway), so that the
# KL of updates 75-100 compares. docs/stability.md reads the cells.
#   python -m pi_jax.sweep diagnosis_walker2d
#   python -m pi_jax.report results/diagnosis/walker2d/*   # updates.md: KL, branch update sizes
base: paper
out: results/diagnosis/walker2d
seeds: 3
steps: 204800
set: {anneal_learning_rate: false}
grid:
  - {env: [Walker2d-v5], policy: [pi, mlp]}                                         # the gap
  - {env: [Walker2d-v5], policy: [pi], lstm_learning_rate_scale: [0.3, 0.1]}        # PI's own step size
  - {env: [Walker2d-v5], policy: [pi], adam_eps: [1.0e-5]}                          # Baselines' epsilon
  - {env: [Walker2d-v5], policy: [pi, mlp], target_kl: [0.02]}                      # a KL stop (protocol)
  - {env: [Walker2d-v5], policy: [pi, mlp], num_minibatches: [4]}                   # 8 sequences per minibatch (protocol)
