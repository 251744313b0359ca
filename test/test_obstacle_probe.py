"""The latent probe (policy_node.obstacle.probe): a linear code is found, noise is not."""
from __future__ import annotations

import numpy as np
import pytest

from policy_node.obstacle.probe import fit_score, pixel_components

pytestmark = pytest.mark.unit


def test_a_latent_that_codes_the_position_linearly_scores_one_and_noise_scores_none():
    rng = np.random.default_rng(0)
    y = rng.normal(0, 0.05, (400, 3))
    coded = np.c_[y @ rng.normal(size=(3, 16)) + 1e-4 * rng.normal(size=(400, 16))]
    good = fit_score(coded, y)
    assert all(good[t]["r2"] > 0.99 for t in ("along", "side", "up"))
    assert good["side"]["sign_accuracy"] > 0.98 and good["up"]["sign_accuracy"] > 0.98  # ridge: tiny values may flip
    noise = fit_score(rng.normal(size=(400, 16)), y)
    assert all(noise[t]["r2"] < 0.1 for t in ("along", "side", "up"))
    assert 0.35 < noise["side"]["sign_accuracy"] < 0.65


def test_pixel_components_use_the_fit_half_only():
    rng = np.random.default_rng(1)
    images = rng.integers(0, 255, (40, 128, 128, 3), dtype=np.uint8)
    a = pixel_components(images, fit=20)
    changed = images.copy()
    changed[20:] = 0  # the scored half does not move the basis
    b = pixel_components(changed, fit=20)
    assert a.shape == (40, 16) and np.allclose(a[:20], b[:20])
