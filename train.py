"""Train a policy: `python train.py --env hopper --policy pi --seeds 5` (see --help)."""

import sys

from pi_jax.train import main

if __name__ == "__main__":
    sys.exit(main())
