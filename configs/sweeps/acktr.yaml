# ACKTR beside PPO on hopper (issue: the paper's second algorithm): the pi and mlp policies, ACKTR
# with configs/acktr.yaml, 5 seeds x 2M env steps; the PPO cells are results/table1/brax-hopper-*.
#   python -m pi_jax.sweep acktr
#   python -m pi_jax.report results/table1/brax-hopper-pi results/table1/brax-hopper-mlp results/acktr/* --out docs/acktr
base: acktr
out: results/acktr
seeds: 5
steps: 2e6
grid:
  env: [brax-hopper]
  policy: [pi, mlp]
  algorithm: [acktr]
