"""THOR: Tracking Holistic Object Representations (thesis chapter 4), ROS free.

THOR wraps a base tracker whose template similarity is an inner product
``z_j ⋆ z_k`` and which scores many templates in one batched correlation
(:class:`thor_tracker_node.base_trackers.SiameseTracker`). It keeps

- a long-term memory (LTM) of ``k_lt`` templates maximizing the Gram
  determinant |G| (Eq. 4.1-4.2), the base template z_1 fixed in slot 0; a
  candidate must pass a lower bound on similarity: static
  (z_c ⋆ z_1 > l G_11), dynamic (Eq. 4.3, minus the STM diversity gamma) or
  ensemble (Eq. 4.4, against every stored template);
- a short-term memory (STM) of the latest ``k_st`` templates, first in first
  out, whose diversity gamma (Eq. 4.5) feeds the dynamic bound.

Templates are masked with a tapered cosine (Tukey) window before any Gram
computation (section 4.1.1); all templates' activation maps are modulated by
their score-weighted mean (4.1.3); the ST-LT switch uses the STM's best box
unless its IoU with the LTM's best box falls below ``iou_threshold``, in which
case the LTM's box wins and the STM is reinitialized with it (4.1.3); only
every ``dilation``-th frame is a template candidate (4.1.4).

Conventions and choices the thesis leaves open, stated once here:

- LTM Gram entries are divided by the base template's self-similarity
  z_1 ⋆ z_1, so G_11 = 1 (the thesis's normalization "against G_11" for
  numerically sane determinants); the bounds are then Eq. 4.3/4.4 verbatim,
  gamma in [0, 1] comparable with l G_11 = l.
- Eq. 4.5 is used as published: the sum runs over the Gram entries strictly
  above the diagonal (i < j) and is normalized by N(N+1)/2 G_st,max. For
  non-negative similarities this puts gamma in [2/(N+1), 1], not [0, 1]:
  identical templates give 2/(N+1) (0.5 for K_st = 3), orthogonal ones 1, and
  an STM holding a single template (just after a reinitialization) 1, so the
  dynamic bound (Eq. 4.3) is loosest right after the ST-LT switch fired.
  gamma is clipped to [0, 1] (it can leave that range only for negative
  similarities).
- While the LTM has free slots, a candidate that passes the bound and is not
  linearly dependent on the stored templates takes a free slot. Once full, a
  candidate enters only by replacing the slot (never slot 0) whose
  replacement gives the largest |G|, and only if that |G| exceeds the current
  one; so |G| never decreases and z_1 never leaves.
- The STM starts holding z_1; reinitializing it means emptying it and storing
  the template of the LTM's box of that frame.

Faults of the public reference implementation that this one avoids: the STM
Gram matrix is updated in row and column of the replaced slot together, so it
stays symmetric; base trackers reset their score normalization at every
``start``; evaluation reports precision at 20 px and the mean of the
0-50 px curve, each under its own name (see ``metrics.py``).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
import torch

from thor_tracker_node.geometry import iou

if TYPE_CHECKING:
    from thor_tracker_node.base_trackers import SiameseTracker

LOWER_BOUND_TYPES = ("static", "dynamic", "ensemble")


@dataclass
class ThorConfig:
    """THOR's hyperparameters; l and th_IoU: THOR-SiamFC dynamic's tuning winners on the tuning seeds
    (results/tuning_SiamFC.json)."""
    k_st: int = 3  # short-term slots; 0 disables the STM (ablation "no STM")
    k_lt: int = 5  # long-term slots including the base template
    lower_bound: float = 0.7  # l
    lower_bound_type: str = "dynamic"  # static | dynamic | ensemble
    iou_threshold: float = 0.9  # ST-LT switch th_IoU
    tukey_alpha: float = 0.5  # taper fraction of the Tukey window
    masking: bool = True  # Tukey mask before Gram computations
    modulation: bool = True  # modulate activation maps by their score-weighted mean
    dilation: int = 10  # every dilation-th frame is a template candidate

    def validate(self) -> None:
        if self.k_lt < 1:
            raise ValueError(f"k_lt must be >= 1 (slot 0 holds the base template), got {self.k_lt}")
        if self.k_st < 0:
            raise ValueError(f"k_st must be >= 0, got {self.k_st}")
        if self.lower_bound_type not in LOWER_BOUND_TYPES:
            raise ValueError(f"lower_bound_type must be one of {LOWER_BOUND_TYPES}, "
                             f"got {self.lower_bound_type!r}")
        if not 0.0 <= self.iou_threshold <= 1.0:
            raise ValueError(f"iou_threshold must be in [0, 1], got {self.iou_threshold}")
        if not 0.0 <= self.tukey_alpha <= 1.0:
            raise ValueError(f"tukey_alpha must be in [0, 1], got {self.tukey_alpha}")
        if self.dilation < 1:
            raise ValueError(f"dilation must be >= 1, got {self.dilation}")


# --- the mathematics, on plain arrays --------------------------------------------------
def tukey_window(n: int, alpha: float) -> np.ndarray:
    """Tapered cosine window of n points (scipy.signal.windows.tukey, symmetric)."""
    if n == 1:
        return np.ones(1)
    if alpha <= 0:
        return np.ones(n)
    x = np.linspace(0.0, 1.0, n)
    w = np.ones(n)
    lo = x < alpha / 2
    hi = x > 1 - alpha / 2
    w[lo] = 0.5 * (1 + np.cos(np.pi * (2 * x[lo] / alpha - 1)))
    w[hi] = 0.5 * (1 + np.cos(np.pi * (2 * x[hi] / alpha - 2 / alpha + 1)))
    return w


def gram_matrix(vectors: np.ndarray) -> np.ndarray:
    """G_ij = z_i ⋆ z_j of the rows of ``vectors`` (n, D) (Eq. 4.1)."""
    v = np.asarray(vectors, float)
    return v @ v.T


def gram_determinant(gram: np.ndarray) -> float:
    """|G|: the squared volume of the parallelotope spanned by the templates."""
    return float(np.linalg.det(np.asarray(gram, float))) if len(gram) else 0.0


def stm_diversity(gram: np.ndarray) -> float:
    """gamma of Eq. 4.5: 1 - 2 / (N (N + 1) G_max) * sum_{i<j} G_ij, clipped to [0, 1].

    The sum is over the entries strictly above the diagonal, as published; the
    normalization N (N + 1) / 2 is the thesis's too, so identical templates give
    2 / (N + 1), not 0. An empty STM has no diversity to offer: 0."""
    g = np.asarray(gram, float)
    n = len(g)
    if n == 0:
        return 0.0
    g_max = g.max()
    if g_max <= 0:
        return 1.0
    upper = g[np.triu_indices(n, k=1)].sum()
    return float(np.clip(1.0 - 2.0 * upper / (n * (n + 1) * g_max), 0.0, 1.0))


def static_bound(sim_c1: float, g11: float, ell: float) -> bool:
    """z_c ⋆ z_1 > l G_11."""
    return bool(sim_c1 > ell * g11)


def dynamic_bound(sim_c1: float, g11: float, ell: float, gamma: float) -> bool:
    """Eq. 4.3: z_c ⋆ z_1 > l G_11 - gamma."""
    return bool(sim_c1 > ell * g11 - gamma)


def ensemble_bound(sims: np.ndarray, diag: np.ndarray, ell: float) -> bool:
    """Eq. 4.4: z_c ⋆ z_i > l G_ii for every stored template i."""
    return bool(np.all(np.asarray(sims) > ell * np.asarray(diag)))


def modulate(maps: np.ndarray) -> np.ndarray:
    """Multiply every activation map by the score-weighted mean map (normalized to max 1), re-normalize."""
    weights = maps.max(axis=(1, 2))
    mean = np.tensordot(weights, maps, axes=1) / max(weights.sum(), 1e-16)
    mean /= max(mean.max(), 1e-16)
    out = maps * mean[None]
    return out / (out.sum(axis=(1, 2), keepdims=True) + 1e-16)


# --- memories ------------------------------------------------------------------------------
@dataclass
class Template:
    kernel: torch.Tensor  # what the base tracker correlates
    vector: np.ndarray  # flattened (masked) kernel, float64: what the Gram matrix is built from


class ShortTermMemory:
    """FIFO of the latest templates with their Gram matrix, kept symmetric by construction."""

    def __init__(self, capacity: int) -> None:
        self.capacity = capacity
        self.templates: list[Template] = []
        self.gram = np.zeros((0, 0))
        self._oldest = 0

    def __len__(self) -> int:
        return len(self.templates)

    def clear(self) -> None:
        self.templates, self.gram, self._oldest = [], np.zeros((0, 0)), 0

    def add(self, t: Template) -> None:
        if self.capacity == 0:
            return
        if len(self.templates) < self.capacity:
            slot = len(self.templates)
            self.templates.append(t)
            grown = np.zeros((slot + 1, slot + 1))
            grown[:slot, :slot] = self.gram
            self.gram = grown
        else:
            slot = self._oldest
            self.templates[slot] = t
            self._oldest = (self._oldest + 1) % self.capacity
        sims = np.array([t.vector @ other.vector for other in self.templates])
        # Row and column of the replaced slot change together.
        self.gram[slot, :] = sims
        self.gram[:, slot] = sims

    @property
    def gamma(self) -> float:
        return stm_diversity(self.gram)


class LongTermMemory:
    """Templates maximizing |G| under a lower bound; slot 0 is the base template, forever."""

    def __init__(self, capacity: int, ell: float, bound: str) -> None:
        self.capacity, self.ell, self.bound = capacity, ell, bound
        self.templates: list[Template] = []
        self.gram = np.zeros((0, 0))  # normalized: G_11 = 1
        self._norm = 1.0
        self.counts = {"offered": 0, "bound_rejected": 0, "no_volume_gain": 0, "stored": 0}

    def __len__(self) -> int:
        return len(self.templates)

    def reset(self, base: Template) -> None:
        self._norm = float(base.vector @ base.vector)
        if self._norm <= 0:
            raise ValueError("the base template is all zeros: nothing to track")
        self.templates = [base]
        self.gram = np.ones((1, 1))
        # Why candidates were not stored: the evaluation reports how much the bound acts.
        self.counts = {"offered": 0, "bound_rejected": 0, "no_volume_gain": 0, "stored": 0}

    def load(self, templates: list[Template]) -> None:
        """Store saved templates after the base one as they are (no bound, no |G| test): the
        re-run experiment of section 4.2.1 starts the tracker with a previous run's LTM."""
        for t in templates[:max(self.capacity - 1, 0)]:
            self.templates.append(t)
        vecs = np.stack([t.vector for t in self.templates])
        self.gram = gram_matrix(vecs) / self._norm

    @property
    def determinant(self) -> float:
        return gram_determinant(self.gram)

    def similarities(self, t: Template) -> tuple[np.ndarray, float]:
        sims = np.array([t.vector @ s.vector for s in self.templates]) / self._norm
        return sims, float(t.vector @ t.vector) / self._norm

    def passes_bound(self, sims: np.ndarray, gamma: float) -> bool:
        if self.bound == "static":
            return static_bound(sims[0], self.gram[0, 0], self.ell)
        if self.bound == "dynamic":
            return dynamic_bound(sims[0], self.gram[0, 0], self.ell, gamma)
        return ensemble_bound(sims, np.diag(self.gram), self.ell)

    def update(self, t: Template, gamma: float = 0.0) -> bool:
        """Offer a candidate; True when it was stored."""
        if self.capacity <= 1:
            return False
        self.counts["offered"] += 1
        sims, self_sim = self.similarities(t)
        if not self.passes_bound(sims, gamma):
            self.counts["bound_rejected"] += 1
            return False
        stored = self._store(t, sims, self_sim)
        self.counts["stored" if stored else "no_volume_gain"] += 1
        return stored

    def _store(self, t: Template, sims: np.ndarray, self_sim: float) -> bool:
        """A free slot if the candidate adds volume, else the replacement that grows |G| most."""
        n = len(self.templates)
        if n < self.capacity:
            grown = np.empty((n + 1, n + 1))
            grown[:n, :n] = self.gram
            grown[n, :n] = grown[:n, n] = sims
            grown[n, n] = self_sim
            # Residual of the candidate after projecting onto the stored ones (Schur complement).
            residual = self_sim - sims @ np.linalg.solve(self.gram, sims) if n else self_sim
            if residual <= 1e-9 * max(self_sim, 1e-12):
                return False
            self.templates.append(t)
            self.gram = grown
            return True
        current = self.determinant
        best_slot, best_det = -1, current
        for j in range(1, n):
            trial = self.gram.copy()
            trial[j, :] = trial[:, j] = sims
            trial[j, j] = self_sim
            det = gram_determinant(trial)
            if det > best_det:
                best_slot, best_det = j, det
        if best_slot < 0:
            return False
        self.templates[best_slot] = t
        self.gram[best_slot, :] = self.gram[:, best_slot] = sims
        self.gram[best_slot, best_slot] = self_sim
        return True


# --- the tracker ---------------------------------------------------------------------------
@dataclass
class ThorResult:
    box: np.ndarray  # (x, y, w, h) px
    score: float  # best LTM template's confidence (base tracker's normalized peak), [0, 1]
    memory: str  # "stm" or "ltm"
    stm_size: int
    ltm_size: int
    gram_determinant: float
    gamma: float
    ltm_updated: bool = False
    stats: dict = field(default_factory=dict)


class Thor:
    """THOR around a base tracker: ``start(image, box)``, then ``track(image)`` per frame."""

    def __init__(self, base: SiameseTracker, config: ThorConfig | None = None) -> None:
        self.base = base
        self.cfg = config or ThorConfig()
        self.cfg.validate()
        self._mask = None
        self.ltm_updates = 0

    def _template(self, kernel: torch.Tensor) -> Template:
        k = kernel.double()
        if self.cfg.masking:
            if self._mask is None or self._mask.shape != k.shape[-2:]:
                wy = tukey_window(k.shape[-2], self.cfg.tukey_alpha)
                wx = tukey_window(k.shape[-1], self.cfg.tukey_alpha)
                self._mask = torch.from_numpy(np.outer(wy, wx))
            k = k * self._mask
        return Template(kernel=kernel, vector=k.reshape(-1).numpy().copy())

    def start(self, image: np.ndarray, box: np.ndarray,
              long_term: list[Template] | None = None) -> None:
        """Begin a sequence; ``long_term``: templates to put in the LTM after z_1 (a previous
        run's ``ltm.templates[1:]``), as in the re-run experiment of section 4.2.1."""
        z1 = self.base.start(image, box)
        base = self._template(z1)
        self.stm = ShortTermMemory(self.cfg.k_st)
        self.stm.add(base)
        self.ltm = LongTermMemory(self.cfg.k_lt, self.cfg.lower_bound, self.cfg.lower_bound_type)
        self.ltm.reset(base)
        if long_term:
            self.ltm.load(long_term)
        self.frame = 0
        self.ltm_updates = 0
        self._kernels = None

    def _stacked(self) -> torch.Tensor:
        if self._kernels is None:
            self._kernels = torch.stack([t.kernel for t in self.stm.templates + self.ltm.templates])
        return self._kernels

    def _candidate(self, image: np.ndarray, box: np.ndarray) -> Template:
        return self._template(self.base.template(image, box))

    def track(self, image: np.ndarray) -> ThorResult:
        n_st = len(self.stm)
        r = self.base.respond(image, self._stacked())
        maps = modulate(r.maps) if self.cfg.modulation and len(r.maps) > 1 else r.maps
        confidence = maps.max(axis=(1, 2))
        best_lt = n_st + int(np.argmax(confidence[n_st:]))
        picks = [best_lt] if not n_st else [best_lt, int(np.argmax(confidence[:n_st]))]
        # Only the two winners' maps are upsampled for their peaks.
        boxes, mult = self.base.decode(maps[picks], r.scale_idx[picks])
        choice, memory = 0, "ltm"
        if n_st and iou(boxes[1], boxes[0]) >= self.cfg.iou_threshold:
            choice, memory = 1, "stm"
        box = self.base.commit(boxes[choice], mult[choice])
        self.frame += 1
        updated = False
        if memory == "ltm" and self.cfg.k_st > 0 and n_st:
            # ST-LT switch: the STM drifted; restart it from the LTM's box.
            self.stm.clear()
            self.stm.add(self._candidate(image, box))
            self._kernels = None
        if self.frame % self.cfg.dilation == 0:
            cand = self._candidate(image, box)
            self.stm.add(cand)
            updated = self.ltm.update(cand, self.stm.gamma)
            self.ltm_updates += int(updated)
            self._kernels = None
        # The confidence is the LTM's: its templates passed the lower bound, so they are the
        # object; an STM template of a drifted box would happily score the background.
        score = float(np.clip(r.peaks[n_st:].max(), 0.0, 1.0))
        return ThorResult(box=box, score=score, memory=memory,
                          stm_size=len(self.stm), ltm_size=len(self.ltm),
                          gram_determinant=self.ltm.determinant, gamma=self.stm.gamma,
                          ltm_updated=updated)
