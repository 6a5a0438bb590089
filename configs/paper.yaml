# The paper's PPO setup (docs/paper.md), the default of train.py.
# 2048 samples per update and seed = 32 envs x 64 steps; 32 minibatches of one
# whole 64-step environment sequence each (64 samples), 10 epochs.
env: hopper  # Gymnasium's Hopper-v5 (brax-hopper: brax's)
policy: pi
seeds: 5
backend: mjx
max_ls_iterations: 8
total_steps: 2000000
num_envs: 32
rollout_length: 64
num_epochs: 10
num_minibatches: 32
rollout_batching: map
updates_per_chunk: 4
checkpoint_every: 20
keep_checkpoints: 3
learning_rate: 3.0e-4
adam_eps: 1.0e-8
anneal_learning_rate: true
gamma: 0.99
gae_lambda: 0.95
clip_epsilon: 0.2
clip_value_loss: true
entropy_coef: 0.0
value_coef: 0.5
max_grad_norm: 0.5
normalize_advantages: true
normalize_observations: true
normalize_rewards: true
reward_scale: 1.0
lstm_hidden_size: 64
lstm_layers: 1
lstm_head_size: 64
nonlinear_hidden_sizes: [16, 16]
mlp_hidden_sizes: [64, 64]
value_hidden_sizes: [64, 64]
init_log_std: 0.0
