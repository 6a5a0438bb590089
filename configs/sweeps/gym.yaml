# Table 1 of the paper on its seven tasks as Gymnasium v5 defines them (pi_jax/tasks/gymnasium_v5.py),
# the paper's three main tasks first: PI, SCN and MLP policies trained with PPO, 5 seeds x 2M env
# steps each, the paper's PPO setup (configs/paper.yaml): the first results that can be set beside
# the paper's and peers'. Sweep `balanced` is the same table with PI's LSTM step balanced.
#   python -m pi_jax.sweep gym             # run (again: continues where it stopped)
#   python -m pi_jax.sweep gym --status    # where each cell stands
#   python -m pi_jax.report results/gym/* --paper
base: paper
out: results/gym
seeds: 5
steps: 2e6
grid:
  - env: [Hopper-v5, Walker2d-v5, HalfCheetah-v5]
    policy: [pi, scn, mlp]
  - env: [Ant-v5, Humanoid-v5, Reacher-v5, Swimmer-v5]
    policy: [pi, scn, mlp]
