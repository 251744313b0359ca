"""Square crops resized to a network's input size: the one cropping routine of trackers and training."""
from __future__ import annotations

import cv2
import numpy as np


def crop_resized(image: np.ndarray, center: np.ndarray, size: float, out_size: int,
                 pad_color: np.ndarray) -> np.ndarray:
    """The ``size`` x ``size`` px square around ``center`` (continuous px), resized to ``out_size``.

    Outside the image the crop takes ``pad_color`` (SiamFC pads with the mean colour)."""
    s = out_size / float(size)
    # Continuous coordinates: pixel i has its centre at i + 0.5 in both images.
    tx = s * (0.5 - center[0]) + out_size / 2 - 0.5
    ty = s * (0.5 - center[1]) + out_size / 2 - 0.5
    mat = np.array([[s, 0.0, tx], [0.0, s, ty]])
    return cv2.warpAffine(image, mat, (out_size, out_size), flags=cv2.INTER_LINEAR,
                          borderMode=cv2.BORDER_CONSTANT,
                          borderValue=tuple(float(c) for c in pad_color))


def context_size(box_wh: np.ndarray, context: float) -> float:
    """SiamFC's exemplar side: sqrt((w + p)(h + p)) with p = context * (w + h)."""
    pad = context * float(box_wh[0] + box_wh[1])
    return float(np.sqrt((box_wh[0] + pad) * (box_wh[1] + pad)))
