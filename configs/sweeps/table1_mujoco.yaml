# Table 1 on Gymnasium's own physics (issue 68): every cell of Table 1 (the seven Gymnasium v5
# tasks x pi, scn, mlp under the paper preset) and PI under the balanced preset's one change (its
# LSTM step at 0.3 x Adam's), each 10 seeds x 2M env steps on C MuJoCo, in one program per cell
# (seeds 1-10; seeds 1-5 are the five-seed table). Each task's four cells run together, the
# paper's three main tasks first. While it trains, the cells live here; once every cell is done
# they replace the mixed-physics cells of results/gym and results/balanced (docs/campaign.md).
#   python -m pi_jax.sweep table1_mujoco            # run (again: continues where it stopped)
#   python -m pi_jax.sweep table1_mujoco --status   # each cell: done, running, to go; an ETA
base: paper
out: results/table1_mujoco
seeds: 10
steps: 2e6
set: {physics: mujoco}
grid:
  - {env: [Hopper-v5], policy: [pi, scn, mlp]}
  - {env: [Hopper-v5], policy: [pi], lstm_learning_rate_scale: [0.3]}
  - {env: [Walker2d-v5], policy: [pi, scn, mlp]}
  - {env: [Walker2d-v5], policy: [pi], lstm_learning_rate_scale: [0.3]}
  - {env: [HalfCheetah-v5], policy: [pi, scn, mlp]}
  - {env: [HalfCheetah-v5], policy: [pi], lstm_learning_rate_scale: [0.3]}
  - {env: [Swimmer-v5], policy: [pi, scn, mlp]}
  - {env: [Swimmer-v5], policy: [pi], lstm_learning_rate_scale: [0.3]}
  - {env: [Reacher-v5], policy: [pi, scn, mlp]}
  - {env: [Reacher-v5], policy: [pi], lstm_learning_rate_scale: [0.3]}
  - {env: [Ant-v5], policy: [pi, scn, mlp]}
  - {env: [Ant-v5], policy: [pi], lstm_learning_rate_scale: [0.3]}
  - {env: [Humanoid-v5], policy: [pi, scn, mlp]}
  - {env: [Humanoid-v5], policy: [pi], lstm_learning_rate_scale: [0.3]}
