# The paper's ablations on Gymnasium's v5 tasks, under the paper preset: each branch of the PI
# policy trained alone (`linear`, `nonlinear`, `lstm`), and PI with a wider (128 units) or deeper
# (2 layers) LSTM; 5 seeds x 2M env steps each, PPO. Hopper-v5 and Walker2d-v5 are the tasks of the
# brax-task ablations (sweep `ablations`), so the two answers stand side by side; HalfCheetah-v5 is
# the paper's third main task. `pi` is trained again here on the same physics as its ablations (the
# default on a CPU, C MuJoCo; Table 1's PI cells in results/gym ran on MJX): Hopper-v5-pi is a link
# to sweep physics' cell, the same config. Each branch of a trained PI alone is in its eval.json
# (`python -m pi_jax.evaluate RUN --branch all`). The balanced preset's LSTM cells are in sweep
# `balanced`.
#   python -m pi_jax.sweep gym_ablations
base: paper
out: results/gym_ablations
seeds: 5
steps: 2e6
grid:
  - env: [Hopper-v5, Walker2d-v5, HalfCheetah-v5]
    policy: [pi, linear, nonlinear, lstm]
  - env: [Hopper-v5, Walker2d-v5, HalfCheetah-v5]
    policy: [pi]
    lstm_hidden_size: [128]
  - env: [Hopper-v5, Walker2d-v5, HalfCheetah-v5]
    policy: [pi]
    lstm_layers: [2]
