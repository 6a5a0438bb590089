# The paper's PPO setup (configs/paper.yaml) with one change, to the PI policy itself: its
# recurrent branch (the LSTM with its head) takes Adam steps 0.3 x as large as the rest of the
# network. Adam moves every weight by about the learning rate per step, whatever its gradient,
# so the LSTM's 25k weights (97% of PI's policy) moved PI's action about twice as far per update
# as MLP's 5.7k weights move MLP's, and PI's updates were 3-7 x larger in KL (docs/stability.md).
# At 0.3 they are MLP's size (KL 1.1, 0.8 and 1.3 x MLP's on Walker2d-v5, HalfCheetah-v5 and Ant-v5,
# short runs). Every other value is the paper's, for every policy alike; `mlp`
# and `scn` have no recurrent branch and train exactly as under `paper`.
#   python train.py --config balanced --env hopper --policy pi
base: paper
lstm_learning_rate_scale: 0.3
