"""The models: flax networks and nothing that trains them.

`networks` (the policies as sums of named branches: linear, nonlinear, lstm; the value network),
`lstm` (one LSTM layer with a hand-written backward pass, on `nn.OptimizedLSTMCell` parameters),
its recurrent loops two ways, `lstm_loops` (XLA scans) and `lstm_kernel` with `csrc/lstm_cpu.cc`
(one C++ call each on the CPU), `lstm_path` (which of the two a CPU runs: timed once per machine),
and `taps` (how a network shows a curvature-based learner its dense products). May import: pi_jax.config,
pi_jax.errors, pi_jax.native.
"""
