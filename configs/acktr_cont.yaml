# ACKTR as its authors ran it on MuJoCo: OpenAI Baselines' original continuous-control ACKTR
# (baselines/acktr/acktr_cont.py, run_mujoco.py, value_functions.py; read at openai/baselines
# 225fac4), with our policies (pi, mlp, scn) and our K-FAC blocks:
#   python train.py --config acktr_cont --env hopper --policy pi
# configs/acktr.yaml is Baselines' refactored, Atari-style ACKTR; docs/acktr.md sets the two side
# by side, with what this preset does not take from acktr_cont.py.
algorithm: acktr
env: hopper
policy: pi
seeds: 5
backend: mjx
max_ls_iterations: 8
total_steps: 2000000
# run_mujoco.py: timesteps_per_batch=2500; the nearest whole number of 64-step rollouts is 40 x 64
num_envs: 40
rollout_length: 64
num_epochs: 1                # unused by ACKTR (one step per rollout)
num_minibatches: 1           # unused by ACKTR (the whole rollout is the batch)
rollout_batching: map
updates_per_chunk: 4
checkpoint_every: 20
keep_checkpoints: 3
# --- the policy's K-FAC (acktr_cont.py: KfacOptimizer(learning_rate=stepsize, momentum=0.9,
# kfac_update=2, epsilon=1e-2, stats_decay=0.99), clip_kl at KfacOptimizer's default)
learning_rate: 0.03          # acktr_cont.py: stepsize starts at 0.03...
kfac_desired_kl: 0.002       # ...and adapts to the KL: run_mujoco.py desired_kl=0.002
anneal_learning_rate: false  # the step size adapts instead
kfac_momentum: 0.9           # momentum=0.9 (the value function's too)
kfac_kl_clip: 0.01           # KfacOptimizer's default clip_kl
kfac_damping: 0.01           # epsilon=1e-2
kfac_stats_decay: 0.99       # stats_decay=0.99
kfac_inverse_every: 2        # kfac_update=2 (the value function's too)
# --- the value network's own K-FAC (value_functions.py: NeuralNetValueFunction)
value_fit: separate
value_fit_steps: 25          # fit(): 25 updates per batch
value_learning_rate: 0.001   # KfacOptimizer(learning_rate=0.001...
value_kfac_kl_clip: 0.3      # ...clip_kl=0.3...
value_kfac_damping: 0.1      # ...epsilon=0.1...
value_kfac_stats_decay: 0.95 # ...stats_decay=0.95)
# --- returns and advantages (run_mujoco.py: gamma=0.99, lam=0.97; acktr_cont.py standardises)
gamma: 0.99
gae_lambda: 0.97
normalize_advantages: true
entropy_coef: 0.0            # acktr_cont.py's loss has no entropy term
value_coef: 0.5              # unused with value_fit: separate
normalize_observations: true # acktr_cont.py: ZFilter, a running mean/std of observations
normalize_rewards: false     # acktr_cont.py does not scale rewards: the value network fits raw returns
reward_scale: 1.0
lstm_hidden_size: 64
lstm_layers: 1
lstm_head_size: 64
nonlinear_hidden_sizes: [16, 16]
mlp_hidden_sizes: [64, 64]
value_hidden_sizes: [64, 64]
init_log_std: 0.0            # policies.py: logstd starts at 0
