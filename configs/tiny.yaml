# A few seconds of training after compile: for tests, notebooks and smoke runs.
env: brax-inverted_pendulum
policy: pi
seeds: 2
total_steps: 256
num_envs: 4
rollout_length: 16
num_epochs: 2
num_minibatches: 2
updates_per_chunk: 2
lstm_hidden_size: 8
lstm_head_size: 8
nonlinear_hidden_sizes: [4]
mlp_hidden_sizes: [8, 8]
value_hidden_sizes: [8, 8]
