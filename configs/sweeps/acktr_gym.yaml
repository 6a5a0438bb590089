# Baselines' refactored ACKTR (configs/acktr.yaml) on the paper's two main tasks as Gymnasium v5
# defines them, beside the original continuous-control ACKTR (sweep acktr_cont) and PPO (sweep
# gym): the pi and mlp policies, 5 seeds x 2M env steps. results/acktr holds the same on brax's hopper.
#   python -m pi_jax.sweep acktr_gym
base: acktr
out: results/acktr_gym
seeds: 5
steps: 2e6
grid:
  env: [Hopper-v5, HalfCheetah-v5]
  policy: [pi, mlp]
  algorithm: [acktr]
