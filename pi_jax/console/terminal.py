"""What a person at the terminal sees and does during training: the progress bar and Ctrl-C."""

from __future__ import annotations

import contextlib
import math
import signal
import sys

import numpy as np

from pi_jax.console.stderr_filter import STOP_SIGNALS


class Progress:
    """A tqdm bar over env steps (all seeds), with the latest return per seed."""

    def __init__(self, total_steps: int, done_steps: int, enabled: bool):
        from tqdm.auto import tqdm

        self.bar = tqdm(
            total=total_steps,
            initial=done_steps,
            unit="step",
            unit_scale=True,
            dynamic_ncols=True,
            disable=not enabled,
            file=sys.stderr,
            desc="training",
        )

    def update(self, steps: int, latest_returns: np.ndarray) -> None:
        shown = " ".join("-" if math.isnan(r) else f"{r:.0f}" for r in latest_returns)
        self.bar.set_postfix_str(f"return/seed [{shown}]", refresh=False)
        self.bar.update(steps)

    def close(self) -> None:
        self.bar.close()


class StopRequests:
    """Turns SIGINT, SIGTERM and SIGUSR1/2 into a request to stop after the current chunk.

    The compiled chunk is left to finish (its input buffers are donated, so
    abandoning it would lose the state); a second Ctrl-C stops at once. SIGUSR1/2
    are what clusters send before a job's time runs out or it is preempted
    (SLURM's `--signal`, submitit's USR2), and their default action would kill the
    run without a checkpoint.
    """

    SIGNALS = STOP_SIGNALS

    def __init__(self):
        self.requested: str | None = None

    def _handle(self, signum, frame):
        if self.requested is not None and signum == signal.SIGINT:
            raise KeyboardInterrupt
        self.requested = signal.Signals(signum).name
        try:
            print(
                f"\npi_jax: {self.requested} received; saving after the current chunk (Ctrl-C again to stop at once)",
                file=sys.stderr,
                flush=True,
            )
        except OSError:  # stderr gone (a closed terminal or pipe): the request must still stand
            pass

    @contextlib.contextmanager
    def installed(self):
        import threading

        if threading.current_thread() is not threading.main_thread():
            yield self
            return
        previous = {sig: signal.signal(sig, self._handle) for sig in self.SIGNALS}
        try:
            yield self
        finally:
            for sig, handler in previous.items():
                signal.signal(sig, handler)
