# The paper's ablations on hopper and walker2d: each branch of the PI policy trained alone, and PI
# with a wider (128 units) or deeper (2 layers) LSTM; 5 seeds x 2M env steps, PPO.
# Each branch of a *trained* PI alone is `python -m pi_jax.evaluate RUN --branch all`,
# which every cell's eval.json holds for a pi run (results/table1/brax-hopper-pi).
base: paper
out: results/ablations
seeds: 5
steps: 2e6
grid:
  - env: [brax-hopper, brax-walker2d]
    policy: [linear, nonlinear, lstm]
  - env: [brax-hopper, brax-walker2d]
    policy: [pi]
    lstm_hidden_size: [128]
  - env: [brax-hopper, brax-walker2d]
    policy: [pi]
    lstm_layers: [2]
