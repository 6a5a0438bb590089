"""One training run on the host: the driver around the compiled program, and its files.

`experiment` (build, compile and run the chunks of updates; `train`), `checkpoints` (orbax: save,
restore, the policy-only part), `directory` (the run directory's files and its lock), `metrics`
(learning curves and the Table-1 metrics), `devices` (the seeds split over the CPU's cores),
`watchdog` (when a training process has stalled), `resources` and `versions` (what a run
records). May import: pi_jax.learners and everything below it.
"""
