# The paper's Table 1: PI, SCN and MLP policies trained with PPO on its seven MuJoCo
# tasks, 5 seeds x 2M env steps each, the paper's PPO setup (configs/paper.yaml).
#   python -m pi_jax.sweep table1             # run (again: continues where it stopped)
#   python -m pi_jax.sweep table1 --status    # where each cell stands
#   python -m pi_jax.report results/table1/* --paper
# The paper's main tasks (hopper, walker2d, halfcheetah) come first.
base: paper
out: results/table1
seeds: 5
steps: 2e6
grid:
  env: [brax-hopper, brax-walker2d, brax-halfcheetah, brax-ant, brax-humanoid, brax-reacher, brax-swimmer]
  policy: [pi, scn, mlp]
