# Table 1 again with the `balanced` preset (configs/balanced.yaml: the paper's PPO, the PI
# policy's LSTM branch stepped at 0.3 x Adam's rate), on Gymnasium's v5 tasks. The preset changes
# only the policies with a recurrent branch, so it reruns PI on every task and the `lstm` branch
# trained alone (the paper's ablation) and PI with a wider (128 units) or deeper (2 layers) LSTM on
# Hopper-v5 and Walker2d-v5 (sweep gym_ablations: the same under `paper`); MLP and SCN train exactly as
# under `paper` (sweep gym), and their cells there are this table's too.
#   python -m pi_jax.sweep balanced
#   python -m pi_jax.report results/balanced/*-pi results/gym/*-scn results/gym/*-mlp --paper
base: balanced
out: results/balanced
seeds: 5
steps: 2e6
grid:
  - env: [Hopper-v5, Walker2d-v5, HalfCheetah-v5, Ant-v5, Humanoid-v5, Reacher-v5, Swimmer-v5]
    policy: [pi]
  - env: [Hopper-v5, Walker2d-v5]
    policy: [lstm]
  - env: [Hopper-v5, Walker2d-v5]
    policy: [pi]
    lstm_hidden_size: [128]
  - env: [Hopper-v5, Walker2d-v5]
    policy: [pi]
    lstm_layers: [2]
