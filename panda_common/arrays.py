"""Array helpers for the 1 kHz paths, where numpy's per-call overhead is most of the cost."""
from __future__ import annotations

import numpy as np


def clip(x: np.ndarray, low: np.ndarray | float, high: np.ndarray | float) -> np.ndarray:
    """``np.clip(x, low, high)``, the same values (NaN stays NaN; ``high`` wins where ``low > high``), without
    ``np.clip``'s argument handling: 2.3 against 4.7 us for 7 values (numpy 2.4), and a controller tick clips
    about ten times."""
    return np.minimum(np.maximum(x, low), high)
