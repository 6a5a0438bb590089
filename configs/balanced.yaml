# The paper's PPO setup (configs/paper.yaml) with one change, to the PI policy itself: its
# recurrent branch (the LSTM with its head) takes Adam steps 0.3 x as large as the rest of the
# network. Adam moves every weight by about the learning rate per step, whatever its gradient,
# so the LSTM's 25k weights (97% of PI's policy) moved PI's action about twice as far per update
# as MLP's 5.7k weights move MLP's, and PI's updates were 3-7 x larger in KL (docs/stability.md).
# At 0.3 they are MLP's size (KL 1.1, 0.8 and 1.3 x MLP's on Walker2d-v5, HalfCheetah-v5 and Ant-v5,
# short runs). Every other value is the paper's, for every policy alike; `mlp`
# and `scn` have no recurrent branch and train exactly as under `paper`.
#   python train.py --config balanced --env hopper --policy pi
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
lstm_learning_rate_scale: 0.3   # the one change (paper: 1)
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
