# ACKTR as its authors ran it on MuJoCo (configs/acktr_cont.yaml: Baselines' original
# continuous-control ACKTR) beside the refactored ACKTR (configs/acktr.yaml, sweep acktr_gym) and
# PPO (sweep gym), on the paper's two main tasks as Gymnasium v5 defines them: the pi and mlp
# policies, 5 seeds x 2M env steps.
#   python -m pi_jax.sweep acktr_cont
#   python -m pi_jax.report results/gym/Hopper-v5-pi results/gym/Hopper-v5-mlp results/acktr_gym/Hopper-v5-* results/acktr_cont/Hopper-v5-*
base: acktr_cont
out: results/acktr_cont
seeds: 5
steps: 2e6
grid:
  env: [Hopper-v5, HalfCheetah-v5]
  policy: [pi, mlp]
  algorithm: [acktr]
