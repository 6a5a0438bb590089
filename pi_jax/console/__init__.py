"""What a run shows and hears in the terminal: `terminal` (the progress bar; Ctrl-C, SIGTERM and
the SLURM signals as stop requests), `quiet` and `stderr_filter` (the dependencies' two known,
harmless messages, dropped at their source). Shared by every layer. May import: pi_jax.errors
(nothing else of pi_jax).
"""
