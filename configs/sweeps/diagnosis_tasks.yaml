# Issue 28's second screen: does the setting that brought PI's updates to MLP's size on
# Walker2d-v5 (lstm_learning_rate_scale 0.3: diagnosis_walker2d) do the same on the paper's other
# main task and on the one where PI fell furthest behind? The protocol of diagnosis_walker2d:
# 3 seeds x 100 updates, the paper preset at a constant learning rate.
#   python -m pi_jax.sweep diagnosis_tasks
#   python -m pi_jax.report results/diagnosis/tasks/* --updates 75-100
base: paper
out: results/diagnosis/tasks
seeds: 3
steps: 204800
set: {anneal_learning_rate: false}
grid:
  - {env: [HalfCheetah-v5], policy: [pi, mlp]}
  - {env: [HalfCheetah-v5], policy: [pi], lstm_learning_rate_scale: [0.3]}
  - {env: [Ant-v5], policy: [pi]}
  - {env: [Ant-v5], policy: [pi], lstm_learning_rate_scale: [0.3]}
  - {env: [Ant-v5], policy: [mlp]}
