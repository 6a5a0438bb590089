# ACKTR (Wu et al. 2017) on the paper's tasks: `python train.py --algo acktr --env hopper --policy pi`.
# The paper states only "K-FAC optimiser, learning rate 3e-4, momentum 0.9" (docs/paper.md);
# where it is silent the values are OpenAI Baselines' ACKTR (baselines/acktr/acktr.py, its
# KfacOptimizer), and where ACKTR has no such setting, the paper's PPO preset (configs/paper.yaml).
algorithm: acktr
env: hopper
policy: pi
seeds: 5
backend: mjx
max_ls_iterations: 8
total_steps: 2000000
# one K-FAC step per rollout of 32 envs x 64 steps (2048 samples, as PPO's batch per update;
# Baselines' MuJoCo default is 2500 steps per update)
num_envs: 32
rollout_length: 64
num_epochs: 1                # unused by ACKTR (one step per rollout)
num_minibatches: 1           # unused by ACKTR (the whole rollout is the batch)
rollout_batching: map
updates_per_chunk: 4
checkpoint_every: 20
keep_checkpoints: 3
learning_rate: 0.25           # Baselines (and ikostrikov's KFACOptimizer); the paper states 3e-4, which does
                             # not learn here (docs/acktr.md: inverted_pendulum, 40 updates: 8.6 vs 94)
anneal_learning_rate: true   # Baselines: lrschedule='linear'
kfac_momentum: 0.9           # the paper (and Baselines)
kfac_kl_clip: 0.001          # Baselines: kfac_clip
kfac_damping: 0.01           # Baselines: KfacOptimizer(epsilon=0.01)
kfac_stats_decay: 0.99       # Baselines: stats_decay
kfac_inverse_every: 1        # Baselines: kfac_update=1 (refreshed every update)
gamma: 0.99                  # the paper, Baselines
gae_lambda: 0.95             # the paper's PPO setting (GAE is shared with PPO; Baselines' ACKTR uses n-step returns)
entropy_coef: 0.01           # Baselines: ent_coef
value_coef: 0.5              # Baselines: vf_coef
normalize_advantages: false  # Baselines' ACKTR does not standardise advantages
normalize_observations: true # as PPO here (Baselines' MuJoCo runs use VecNormalize)
normalize_rewards: true
reward_scale: 1.0
lstm_hidden_size: 64
lstm_layers: 1
lstm_head_size: 64
nonlinear_hidden_sizes: [16, 16]
mlp_hidden_sizes: [64, 64]
value_hidden_sizes: [64, 64]
init_log_std: 0.0
