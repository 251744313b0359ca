"""Learning curves over seeds: each run's episodes binned by the environment step they ended at, then
the mean ± std over runs per bin (a bin no episode of a run ended in is NaN for that run and left out)."""
from __future__ import annotations

import warnings

import numpy as np

CURVE_BINS = 40  # a learning curve's step bins over the budget


def binned_curves(runs: list[tuple[np.ndarray, np.ndarray]], budget: int,
                  bins: int = CURVE_BINS) -> tuple[np.ndarray, np.ndarray]:
    """Bin centres, and per run (steps, values) the mean value of its episodes that ended in each bin
    (NaN: none did)."""
    edges = np.linspace(0, budget, bins + 1)
    per_run = []
    for steps, values in runs:
        idx = np.digitize(steps, edges) - 1
        per_run.append([np.mean(values[idx == b]) if np.any(idx == b) else np.nan for b in range(bins)])
    return 0.5 * (edges[1:] + edges[:-1]), np.array(per_run, dtype=float).reshape(len(runs), bins)


def nan_mean_std(arr: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per column, ignoring NaN; a column without a value (a bin no episode ended in) stays NaN, a gap in
    the line."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return np.nanmean(arr, axis=0), np.nanstd(arr, axis=0)


def band(runs: list[tuple[np.ndarray, np.ndarray]], budget: int,
         bins: int = CURVE_BINS) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Bin centres and the mean and std over ``runs`` of :func:`binned_curves`."""
    centres, arr = binned_curves(runs, budget, bins)
    mean, std = nan_mean_std(arr)
    return centres, mean, std
