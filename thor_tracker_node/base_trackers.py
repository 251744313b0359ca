"""Base trackers with an inner-product template interface: the SiamFC pipeline on two embeddings.

A base tracker embeds templates (exemplar crops) and search crops in a space
where similarity is an inner product ``z_j ⋆ z_k`` (sum of the element-wise
product); tracking correlates template kernels with the search features.
:class:`SiameseTracker` is SiamFC's inference (Bertinetto et al. 2016): a
3-scale search pyramid around the last position, the scale penalty,
min/sum-normalized and cubic-upsampled response maps mixed with a cosine
(Hann) window, peak -> displacement, damped scale update; no template update.
It scores any number of templates in one batched correlation, which is what
THOR builds on (:mod:`thor_tracker_node.thor`).

Embeddings: :class:`SiamFCTracker` (the small trained network of
:mod:`siamfc_net`) and :class:`NCCTracker` (training free: zero-mean, unit-norm
RGB pixels, whose correlation divided by the local search norm is normalized
cross-correlation). :class:`SiamRPNTracker` keeps the template interface but
replaces SiamFC's inference by SiamRPN's (anchors, box regression, penalties;
the small network of :mod:`siamrpn_net`).

The confidence score of a prediction is its raw correlation peak divided by
the base template's peak on the first frame; that reference is set again by
every :meth:`SiameseTracker.start`, so no normalization leaks between sequences.
"""
from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import TYPE_CHECKING

import cv2
import numpy as np
import torch
import torch.nn.functional as F

from thor_tracker_node.crops import context_size, crop_resized
from thor_tracker_node.geometry import box_center

if TYPE_CHECKING:
    from thor_tracker_node.siamfc_net import SiamEmbedding
    from thor_tracker_node.siamrpn_net import SiamRPNNet


@dataclass
class SiamFCParams:
    """SiamFC's inference hyperparameters (defaults: SiamFC's)."""
    context: float = 0.5  # exemplar context, fraction of (w + h)
    scale_num: int = 3
    scale_step: float = 1.0375
    scale_penalty: float = 0.9745
    scale_lr: float = 0.59
    window_influence: float = 0.176
    response_up: int = 16
    min_size_px: float = 4.0

    def validate(self) -> None:
        if self.scale_num < 1 or self.scale_num % 2 == 0:
            raise ValueError(f"scale_num must be odd and >= 1, got {self.scale_num}")
        if not 0.0 <= self.window_influence <= 1.0:
            raise ValueError(f"window_influence must be in [0, 1], got {self.window_influence}")
        if not 0.0 < self.scale_penalty <= 1.0:
            raise ValueError(f"scale_penalty must be in (0, 1], got {self.scale_penalty}")
        if not 0.0 <= self.scale_lr <= 1.0:
            raise ValueError(f"scale_lr must be in [0, 1], got {self.scale_lr}")
        if self.response_up < 1:
            raise ValueError(f"response_up must be >= 1, got {self.response_up}")


@dataclass
class Responses:
    """One frame's evaluation of N templates (one row each)."""
    maps: np.ndarray  # (N, h, w) normalized, windowed maps at each template's best scale
    scale_idx: np.ndarray  # (N,) chosen scale per template
    peaks: np.ndarray  # (N,) raw correlation peak at that scale (confidence before normalization)


class SiameseTracker(ABC):
    """SiamFC inference over an embedding; subclasses supply the embedding and its correlation."""

    exemplar_size: int
    instance_size: int
    total_stride: int  # search-crop px per response cell
    name: str

    def __init__(self, params: SiamFCParams | None = None) -> None:
        self.p = params or SiamFCParams()
        self.p.validate()
        self.scale_factors = self.p.scale_step ** np.linspace(
            -(self.p.scale_num // 2), self.p.scale_num // 2, self.p.scale_num)
        self._window = None
        self.base_kernel: torch.Tensor | None = None
        self.score_reference = 1.0

    # --- the embedding (subclasses) -------------------------------------------------
    @abstractmethod
    def embed_exemplar(self, crop: torch.Tensor) -> torch.Tensor:
        """(1, 3, e, e) float crop -> (C, k, k) kernel."""

    @abstractmethod
    def embed_search(self, crops: torch.Tensor) -> torch.Tensor:
        """(S, 3, i, i) float crops -> (S, C, H, W) features."""

    @abstractmethod
    def correlate(self, search: torch.Tensor, kernels: torch.Tensor) -> torch.Tensor:
        """(S, C, H, W) x (N, C, k, k) -> (S, N, h, w) similarity maps, in one call."""

    # --- the inner product --------------------------------------------------------
    @staticmethod
    def inner(a: torch.Tensor, b: torch.Tensor) -> float:
        """``a ⋆ b``: the correlation of two templates at full overlap."""
        return float(torch.sum(a.double() * b.double()))

    # --- state ------------------------------------------------------------------
    def start(self, image: np.ndarray, box: np.ndarray) -> torch.Tensor:
        """Begin a sequence at ``box`` (x, y, w, h): resets all per-sequence state; returns z_1."""
        box = np.asarray(box, float)
        if box.shape != (4,) or not np.all(np.isfinite(box)) or box[2] <= 0 or box[3] <= 0:
            raise ValueError(f"the initial box must be finite (x, y, w, h) with w, h > 0, got {box}")
        self.image_size = np.array([image.shape[1], image.shape[0]], float)
        self.avg_color = image.reshape(-1, 3).mean(axis=0)
        self.pos = box_center(box)
        self.size = box[2:].copy()
        self.z_sz = context_size(self.size, self.p.context)
        self.x_sz = self.z_sz * self.instance_size / self.exemplar_size
        self.base_kernel = self.template(image, box)
        self.score_reference = 1.0
        first = self.respond(image, self.base_kernel[None])
        self.score_reference = max(float(first.peaks[0]), 1e-12)
        return self.base_kernel

    def template(self, image: np.ndarray, box: np.ndarray) -> torch.Tensor:
        """The template kernel z of ``box`` in ``image``, cropped with the exemplar context at the current scale."""
        crop = crop_resized(image, box_center(box), self.z_sz, self.exemplar_size, self.avg_color)
        return self.embed_exemplar(_to_tensor(crop[None]))

    # --- one frame --------------------------------------------------------------
    @torch.no_grad()
    def respond(self, image: np.ndarray, kernels: torch.Tensor) -> Responses:
        """Every template in ``kernels`` (N, C, k, k) against the scale pyramid: one correlation.

        Maps stay at response resolution; :meth:`decode` upsamples only the
        maps whose peaks are wanted, so the cost of many templates stays small."""
        crops = np.stack([crop_resized(image, self.pos, self.x_sz * f, self.instance_size,
                                       self.avg_color) for f in self.scale_factors])
        raw = self.correlate(self.embed_search(_to_tensor(crops)), kernels)  # (S, N, h, w)
        raw = raw.permute(1, 0, 2, 3).numpy()  # (N, S, h, w)
        penalty = np.full(len(self.scale_factors), self.p.scale_penalty, np.float32)
        penalty[len(self.scale_factors) // 2] = 1.0
        scored = raw * penalty[None, :, None, None]
        n = raw.shape[0]
        scale_idx = scored.reshape(n, len(penalty), -1).max(axis=2).argmax(axis=1)
        best = scored[np.arange(n), scale_idx]  # (N, h, w)
        peaks = best.reshape(n, -1).max(axis=1).astype(float) / self.score_reference
        best = best - best.min(axis=(1, 2), keepdims=True)
        best /= best.sum(axis=(1, 2), keepdims=True) + 1e-16
        maps = (1 - self.p.window_influence) * best + self.p.window_influence * self._hann(best.shape[-1])
        return Responses(maps=maps.astype(np.float32), scale_idx=scale_idx, peaks=peaks)

    def decode(self, maps: np.ndarray, scale_idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Upsampled (bicubic) peak of each map -> boxes (N, 4) and damped scale multipliers (N,)."""
        side = maps.shape[-1] * self.p.response_up
        up = np.stack([cv2.resize(m, (side, side), interpolation=cv2.INTER_CUBIC) for m in maps])
        n, u, _ = up.shape
        flat = up.reshape(n, -1).argmax(axis=1)
        peak = np.stack([flat % u, flat // u], axis=1).astype(float)  # (x, y)
        # Cell centres: upsampled pixel j covers response coordinate (j + 0.5) / up - 0.5.
        disp_resp = (peak + 0.5) / self.p.response_up - 0.5 - (u / self.p.response_up - 1) / 2
        f = self.scale_factors[scale_idx]
        disp_img = disp_resp * self.total_stride * (self.x_sz * f[:, None]) / self.instance_size
        mult = (1 - self.p.scale_lr) + self.p.scale_lr * f
        centers = self.pos + disp_img
        sizes = self.size[None] * mult[:, None]
        return np.concatenate([centers - sizes / 2, sizes], axis=1), mult

    def commit(self, box: np.ndarray, scale_mult: float) -> np.ndarray:
        """Accept ``box`` as this frame's prediction; returns it clamped to the image."""
        center = np.clip(box_center(box), 0, self.image_size)
        size = np.clip(box[2:], self.p.min_size_px, self.image_size)
        self.x_sz *= float(scale_mult)
        self.z_sz *= float(scale_mult)
        self.pos, self.size = center, size
        return np.concatenate([center - size / 2, size])

    def track(self, image: np.ndarray) -> tuple[np.ndarray, float]:
        """Plain tracking with the base template only: box (x, y, w, h) and score."""
        r = self.respond(image, self.base_kernel[None])
        boxes, mult = self.decode(r.maps, r.scale_idx)
        return self.commit(boxes[0], mult[0]), float(np.clip(r.peaks[0], 0.0, 1.0))

    def _hann(self, u: int) -> np.ndarray:
        if self._window is None or self._window.shape[0] != u:
            w = np.outer(np.hanning(u), np.hanning(u))
            self._window = (w / w.sum()).astype(np.float32)
        return self._window


def _to_tensor(crops: np.ndarray) -> torch.Tensor:
    return torch.from_numpy(np.ascontiguousarray(crops)).permute(0, 3, 1, 2).float()


class SiamFCTracker(SiameseTracker):
    """SiamFC on the small embedding trained by :mod:`thor_tracker_node.train`."""
    name = "SiamFC"

    def __init__(self, net: SiamEmbedding | None = None, params: SiamFCParams | None = None) -> None:
        from thor_tracker_node import siamfc_net
        self.net = net if net is not None else siamfc_net.load_embedding()
        self.net.eval()
        self.exemplar_size = siamfc_net.EXEMPLAR_SIZE
        self.instance_size = siamfc_net.INSTANCE_SIZE
        self.total_stride = siamfc_net.TOTAL_STRIDE
        super().__init__(params)

    @torch.no_grad()
    def embed_exemplar(self, crop: torch.Tensor) -> torch.Tensor:
        return self.net(crop)[0]

    @torch.no_grad()
    def embed_search(self, crops: torch.Tensor) -> torch.Tensor:
        return self.net(crops)

    def correlate(self, search: torch.Tensor, kernels: torch.Tensor) -> torch.Tensor:
        return F.conv2d(search, kernels)


class NCCTracker(SiameseTracker):
    """Training-free base: normalized cross-correlation of RGB pixels at quarter resolution.

    The template is the exemplar crop, 4x4 average-pooled (15 x 15 x 3), made
    zero-mean and unit-norm, so ``z_j ⋆ z_k`` is the correlation coefficient of
    two templates; search crops pool to 31 x 31, the same 17 x 17 response and
    stride 4 as the SiamFC embedding.
    """
    name = "NCC"

    def __init__(self, params: SiamFCParams | None = None) -> None:
        self.exemplar_size = 63
        self.instance_size = 127
        self.total_stride = 4
        super().__init__(params)

    @staticmethod
    def _pool(crops: torch.Tensor) -> torch.Tensor:
        return F.avg_pool2d(crops / 255.0, 4)

    def embed_exemplar(self, crop: torch.Tensor) -> torch.Tensor:
        z = self._pool(crop)[0]
        z = z - z.mean()
        return z / (z.norm() + 1e-12)

    def embed_search(self, crops: torch.Tensor) -> torch.Tensor:
        return self._pool(crops)

    def correlate(self, search: torch.Tensor, kernels: torch.Tensor) -> torch.Tensor:
        k = kernels.shape[-1]
        num = F.conv2d(search, kernels)  # zero-mean kernels: the local mean drops out
        n = float(search.shape[1] * k * k)
        s1 = F.avg_pool2d(search.sum(dim=1, keepdim=True), k, stride=1) * (k * k)
        s2 = F.avg_pool2d((search * search).sum(dim=1, keepdim=True), k, stride=1) * (k * k)
        local_norm = torch.sqrt(torch.clamp(s2 - s1 * s1 / n, min=1e-8))
        return num / local_norm


@dataclass
class SiamRPNParams:
    """SiamRPN's inference hyperparameters (defaults: the SiamRPN configuration of Li et al.'s code,
    DaSiamRPN's repository: penalty_k 0.055, window influence 0.42, lr 0.295)."""
    context: float = 0.5  # exemplar context, fraction of (w + h)
    penalty_k: float = 0.055  # scale/ratio-change penalty exp(-k (r_c s_c - 1))
    window_influence: float = 0.42  # cosine window weight
    lr: float = 0.295  # size update rate, times the winner's penalized score
    min_size_px: float = 4.0

    def validate(self) -> None:
        if self.penalty_k < 0:
            raise ValueError(f"penalty_k must be >= 0, got {self.penalty_k}")
        if not 0.0 <= self.window_influence <= 1.0:
            raise ValueError(f"window_influence must be in [0, 1], got {self.window_influence}")
        if not 0.0 <= self.lr <= 1.0:
            raise ValueError(f"lr must be in [0, 1], got {self.lr}")
        if self.min_size_px <= 0:
            raise ValueError(f"min_size_px must be > 0, got {self.min_size_px}")


class SiamRPNTracker(SiameseTracker):
    """SiamRPN's inference (Li et al. 2018) on the small network of :mod:`siamrpn_net`.

    One search crop per frame (no scale pyramid: the box regression gives the
    scale); every anchor's target probability is multiplied by SiamRPN's
    penalty on scale change s_c and aspect-ratio change r_c relative to the
    current box, exp(-k (r_c s_c - 1)), mixed with a cosine window, and the
    best proposal's box is the new one, its size moved towards the proposal by
    lr x penalty x score.

    How THOR maps onto it. THOR's template similarity z_j ⋆ z_k is the inner
    product of the backbone's exemplar features (C x 9 x 9), which is what this
    class hands THOR as the template kernel; in SiamFC that inner product *is*
    the response at full overlap, here the classification score is a learned
    function of the same features (3 x 3 adjust, depth-wise correlation, 1 x 1
    head, softmax), so the Gram matrix measures diversity in the embedding the
    score is computed from, not the score itself. THOR's activation map of a
    template is, per position, the largest penalized target probability over
    the k anchors there, mixed with the cosine window: the quantity whose
    argmax is SiamRPN's choice (pysot's pscore maximized over anchors, since
    the window is the same for every anchor of a position). Modulation
    re-weights these positions by the memory's score-weighted mean map; at
    the winning position the proposal stays that template's best anchor.

    ``Responses.scale_idx`` has no scale to hold (one crop); it holds each row's
    template index into the last :meth:`respond`, through which :meth:`decode`
    finds that template's proposals.
    """
    name = "SiamRPN"

    def __init__(self, net: SiamRPNNet | None = None, params: SiamRPNParams | None = None) -> None:
        from thor_tracker_node import siamrpn_net
        self.net = net if net is not None else siamrpn_net.load_siamrpn()
        self.net.eval()
        self.exemplar_size = siamrpn_net.EXEMPLAR_SIZE
        self.instance_size = siamrpn_net.INSTANCE_SIZE
        self.total_stride = siamrpn_net.TOTAL_STRIDE
        self.anchors = siamrpn_net.generate_anchors()  # (k, s, s, 4)
        self._decode_deltas = siamrpn_net.decode_deltas
        self.p = params or SiamRPNParams()
        self.p.validate()
        self.scale_factors = np.ones(1)
        s = self.anchors.shape[1]
        self._cosine = np.outer(np.hanning(s), np.hanning(s)).astype(np.float32)  # pysot's, max ~1
        self._window = None
        self.base_kernel = None
        self.score_reference = 1.0
        self._proposals = None

    @torch.no_grad()
    def embed_exemplar(self, crop: torch.Tensor) -> torch.Tensor:
        return self.net.embed(crop)[0]

    @torch.no_grad()
    def embed_search(self, crops: torch.Tensor) -> torch.Tensor:
        return self.net.embed(crops)

    @torch.no_grad()
    def correlate(self, search: torch.Tensor, kernels: torch.Tensor) -> torch.Tensor:
        """Per position the best anchor's target probability: (1, N, s, s) for one search map."""
        cls, _ = self.net.head(search, kernels)
        return torch.softmax(cls, dim=2)[:, :, 1].amax(dim=1)[None]

    @torch.no_grad()
    def respond(self, image: np.ndarray, kernels: torch.Tensor) -> Responses:
        crop = crop_resized(image, self.pos, self.x_sz, self.instance_size, self.avg_color)
        cls, loc = self.net.head(self.embed_search(_to_tensor(crop[None])), kernels)
        score = torch.softmax(cls, dim=2)[:, :, 1].numpy().astype(float)  # (N, k, s, s)
        boxes = self._decode_deltas(loc.permute(0, 1, 3, 4, 2).numpy(), self.anchors[None])  # crop px
        scale = self.instance_size / self.x_sz  # search-crop px per image px
        target = self.size * scale
        s_c = _change(_padded_size(boxes[..., 2], boxes[..., 3]) / _padded_size(*target))
        r_c = _change((target[0] / target[1]) / (boxes[..., 2] / boxes[..., 3]))
        penalty = np.exp(-(r_c * s_c - 1.0) * self.p.penalty_k)
        pscore = penalty * score
        n = len(score)
        best_anchor = pscore.argmax(axis=1)  # (N, s, s)
        pmap = pscore.max(axis=1)
        maps = (1 - self.p.window_influence) * pmap + self.p.window_influence * self._cosine[None]
        self._proposals = {"boxes": boxes / scale, "pscore": pscore, "penalty": penalty, "score": score,
                           "best_anchor": best_anchor}
        peaks = score.reshape(n, -1).max(axis=1) / self.score_reference
        return Responses(maps=maps.astype(np.float32), scale_idx=np.arange(n), peaks=peaks)

    def decode(self, maps: np.ndarray, scale_idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Best position of each map, that template's best anchor there -> boxes (N, 4); multipliers 1."""
        if self._proposals is None:
            raise RuntimeError("decode() needs a respond() of the same frame first")
        pr = self._proposals
        s = maps.shape[-1]
        out = np.empty((len(maps), 4))
        for j, (m, row) in enumerate(zip(maps, scale_idx)):
            flat = int(np.argmax(m))
            y, x = divmod(flat, s)
            a = pr["best_anchor"][row, y, x]
            cx, cy, w, h = pr["boxes"][row, a, y, x]
            lr = pr["penalty"][row, a, y, x] * pr["score"][row, a, y, x] * self.p.lr
            size = self.size * (1 - lr) + np.array([w, h]) * lr
            center = self.pos + np.array([cx, cy])
            out[j] = np.concatenate([center - size / 2, size])
        return out, np.ones(len(maps))

    def commit(self, box: np.ndarray, scale_mult: float) -> np.ndarray:
        """Accept ``box``; the crop sizes follow the new box (SiamRPN recomputes them every frame)."""
        center = np.clip(box_center(box), 0, self.image_size)
        size = np.clip(box[2:], self.p.min_size_px, self.image_size)
        self.pos, self.size = center, size
        self.z_sz = context_size(self.size, self.p.context)
        self.x_sz = self.z_sz * self.instance_size / self.exemplar_size
        return np.concatenate([center - size / 2, size])


def _change(r: np.ndarray) -> np.ndarray:
    return np.maximum(r, 1.0 / r)


def _padded_size(w: np.ndarray | float, h: np.ndarray | float):
    """SiamRPN's sz(w, h): sqrt((w + p)(h + p)), p = (w + h) / 2."""
    pad = (w + h) * 0.5
    return np.sqrt((w + pad) * (h + pad))
