"""Trained policies, read back and played: `policy` (`load_policy` and the numpy-facing `Policy`)
and `episodes` (full episodes of saved policies in one compiled program, branch by branch). May
import: pi_jax.run and everything below it.
"""
