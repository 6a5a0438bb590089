"""The learning-curve figure: one panel per task, one colour per policy; each seed's curve
smoothed over a window of env steps, then the mean over seeds with a ±1 std band, or the IQM over
seeds with its 95% bootstrap CI (rliable's sample-efficiency curves).
"""

from __future__ import annotations

import pathlib
import warnings
from collections.abc import Sequence

import numpy as np

from pi_jax.analysis import aggregate
from pi_jax.analysis.runs import RunCurves, label_parts, policy_order

POLICY_COLOURS = {
    "pi": "tab:red",
    "scn": "tab:blue",
    "mlp": "tab:green",
    "linear": "tab:purple",
    "nonlinear": "tab:orange",
    "lstm": "tab:brown",
}


VARIANT_COLOURS = ("tab:pink", "tab:olive", "tab:cyan", "tab:gray")


def colours(labels: Sequence[str]) -> dict[str, str]:
    """A colour per label: the policy's (POLICY_COLOURS; its ACKTR run shares it, dashed), and
    for each variant the next of VARIANT_COLOURS."""
    variants = [label for label in dict.fromkeys(labels) if label_parts(label)[2]]
    return {
        label: (
            VARIANT_COLOURS[variants.index(label) % len(VARIANT_COLOURS)]
            if label in variants
            else POLICY_COLOURS.get(label_parts(label)[0], "black")
        )
        for label in labels
    }


def smoothed(env_steps: np.ndarray, values: np.ndarray, window: float) -> np.ndarray:
    """[U] -> [U]: each point the mean of the finite values within +-window/2 env steps of it
    (NaN where there are none); `window` 0 returns `values` as they are."""
    values = np.asarray(values, dtype=float)
    if window <= 0 or values.size == 0:
        return values.copy()
    finite = np.isfinite(values)
    sums = np.concatenate([[0.0], np.cumsum(np.where(finite, values, 0.0))])
    counts = np.concatenate([[0], np.cumsum(finite)])
    low = np.searchsorted(env_steps, env_steps - window / 2, side="left")
    high = np.searchsorted(env_steps, env_steps + window / 2, side="right")
    n = counts[high] - counts[low]
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(n > 0, (sums[high] - sums[low]) / n, np.nan)


def default_window(runs: Sequence[RunCurves]) -> float:
    """The smoothing window when none is given: 1/40 of the longest run, in env steps, to two
    significant digits (50k for a 2M-step run)."""
    longest = max((float(r.env_steps[-1]) for r in runs if len(r.env_steps)), default=0.0)
    return float(f"{longest / 40:.2g}")


def _mean_and_std(curves: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean and std over seeds [S, U] -> [U], ignoring seeds without a value yet."""
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # nanmean/nanstd of all-NaN columns, masked below
        counts = np.isfinite(curves).sum(0)
        return (np.where(counts > 0, np.nanmean(curves, 0), np.nan), np.where(counts > 0, np.nanstd(curves, 0), np.nan))


BANDS = ("std", "iqm")
"""What a curve shows: the mean over seeds with a +-1 std band, or the IQM over seeds with its
95% bootstrap CI (rliable's sample-efficiency curves)."""


def plot_learning_curves(
    runs: Sequence[RunCurves], path: pathlib.Path, window: float | None = None, band: str = "std"
) -> float:
    """One panel per env; per run each seed's curve smoothed over `window` env steps (default
    `default_window`), then the mean over seeds and a +-1 std band (`band` "std") or the IQM
    over seeds and its 95% bootstrap CI ("iqm"), and the raw mean faint behind. Returns the window used."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    window = default_window(runs) if window is None else window
    envs = list(dict.fromkeys(r.env for r in runs))
    colour_of = colours([r.policy for r in runs])
    fig, axes = plt.subplots(1, len(envs), figsize=(5.5 * len(envs), 4), squeeze=False)
    for ax, env in zip(axes[0], envs):
        for run in sorted((r for r in runs if r.env == env), key=lambda r: policy_order(r.policy)):
            colour = colour_of[run.policy]
            style = "--" if label_parts(run.policy)[1] else "-"
            label = f"{run.policy} ({len(run.seeds)} seed{'s' if len(run.seeds) != 1 else ''})"
            if window > 0:
                raw_mean, _ = _mean_and_std(run.returns)
                ax.plot(run.env_steps, raw_mean, color=colour, linewidth=0.6, alpha=0.25)
            curves = (
                np.stack([smoothed(run.env_steps, seed, window) for seed in run.returns])
                if len(run.seeds)
                else run.returns
            )
            if band == "iqm":
                line, low, high = aggregate.iqm_curve(curves)
            else:
                line, std = _mean_and_std(curves)
                low, high = line - std, line + std
            ax.plot(run.env_steps, line, color=colour, label=label, linewidth=1.8, linestyle=style)
            ax.fill_between(run.env_steps, low, high, color=colour, alpha=0.2, linewidth=0)
        ax.xaxis.set_major_formatter(matplotlib.ticker.FuncFormatter(_steps_label))
        ax.set_title(env)
        ax.set_xlabel("env steps per seed")
        ax.set_ylabel("episode return (training)")
        ax.grid(alpha=0.3)
        ax.legend(loc="best")
    smoothing = f"\neach seed smoothed over {_steps_label(window)} env steps (raw mean faint)" if window > 0 else ""
    shown = "IQM over seeds, band its 95% bootstrap CI" if band == "iqm" else "mean over seeds, band ±1 std over seeds"
    fig.suptitle(f"Learning curves: {shown}{smoothing}", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return window


def _steps_label(x: float, _position=None) -> str:
    """200000 -> "200k", 2000000 -> "2M"."""
    for scale, suffix in ((1e6, "M"), (1e3, "k")):
        if abs(x) >= scale:
            return f"{x / scale:g}{suffix}"
    return f"{x:g}"
