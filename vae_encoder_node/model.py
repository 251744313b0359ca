"""The beta-VAE of thesis appendix B.2.2.1: a five-layer CNN encoder and its mirror decoder.

Encoder: five stride-2 convolutions with 6, 32, 64, 128, 256 channels, each
conv -> ReLU -> batch norm; linear mean and log-std heads each followed by
batch norm, the mean squashed by tanh. The decoder mirrors it with transposed
convolutions and returns Bernoulli logits per pixel and channel.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING

import torch
from torch import nn

if TYPE_CHECKING:
    from pathlib import Path

    import numpy as np

IMAGE_SIZE = 128  # px, the thesis's down-sampled camera image
IMAGE_CHANNELS = 3


@dataclass(frozen=True)
class VAEConfig:
    latent_dim: int = 16
    channels: tuple[int, ...] = (6, 32, 64, 128, 256)
    image_size: int = IMAGE_SIZE

    def to_dict(self) -> dict:
        d = asdict(self)
        d["channels"] = list(self.channels)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> VAEConfig:
        return cls(latent_dim=int(d["latent_dim"]), channels=tuple(int(c) for c in d["channels"]),
                   image_size=int(d.get("image_size", IMAGE_SIZE)))

    @property
    def feature_size(self) -> int:
        """Spatial side of the last conv feature map: each layer halves the image."""
        return self.image_size // 2 ** len(self.channels)


class Encoder(nn.Module):
    def __init__(self, config: VAEConfig) -> None:
        super().__init__()
        layers: list[nn.Module] = []
        c_in = IMAGE_CHANNELS
        for c_out in config.channels:
            # The thesis puts batch norm after the activation.
            layers += [nn.Conv2d(c_in, c_out, 4, stride=2, padding=1), nn.ReLU(inplace=True),
                       nn.BatchNorm2d(c_out)]
            c_in = c_out
        self.features = nn.Sequential(*layers, nn.Flatten())
        n_features = c_in * config.feature_size ** 2
        self.mean = nn.Sequential(nn.Linear(n_features, config.latent_dim),
                                  nn.BatchNorm1d(config.latent_dim), nn.Tanh())
        self.log_std = nn.Sequential(nn.Linear(n_features, config.latent_dim),
                                     nn.BatchNorm1d(config.latent_dim))

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Images (N, 3, H, W) in [0, 1] -> latent mean and log-variance (N, latent_dim)."""
        h = self.features(x)
        return self.mean(h), 2.0 * self.log_std(h)


class Decoder(nn.Module):
    def __init__(self, config: VAEConfig) -> None:
        super().__init__()
        self.config = config
        c_last = config.channels[-1]
        n_features = c_last * config.feature_size ** 2
        self.project = nn.Sequential(nn.Linear(config.latent_dim, n_features), nn.ReLU(inplace=True),
                                     nn.BatchNorm1d(n_features))
        layers: list[nn.Module] = []
        reversed_channels = list(reversed(config.channels))
        for c_in, c_out in zip(reversed_channels, reversed_channels[1:]):
            layers += [nn.ConvTranspose2d(c_in, c_out, 4, stride=2, padding=1), nn.ReLU(inplace=True),
                       nn.BatchNorm2d(c_out)]
        last = nn.ConvTranspose2d(reversed_channels[-1], IMAGE_CHANNELS, 4, stride=2, padding=1)
        # Zero at start, so the untrained decoder outputs exactly output_bias.
        nn.init.zeros_(last.weight), nn.init.zeros_(last.bias)
        self.deconv = nn.Sequential(*layers, last)
        # Per-pixel logit bias, set to the dataset's mean image before training: the static
        # scene is then explained from step 0 and the steps go to the arm and the obstacles.
        self.output_bias = nn.Parameter(torch.zeros(IMAGE_CHANNELS, config.image_size, config.image_size))

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        """Latent (N, latent_dim) -> per-pixel Bernoulli logits (N, 3, H, W)."""
        c, s = self.config.channels[-1], self.config.feature_size
        return self.deconv(self.project(z).view(-1, c, s, s)) + self.output_bias

    @torch.no_grad()
    def init_output_bias(self, mean_image: torch.Tensor) -> None:
        """mean_image: uint8 or [0, 1] float (H, W, 3)."""
        p = mean_image.float() / (255.0 if mean_image.dtype == torch.uint8 else 1.0)
        p = p.clamp(0.5 / 255, 1 - 0.5 / 255).permute(2, 0, 1)
        self.output_bias.copy_(torch.log(p) - torch.log1p(-p))


class BetaVAE(nn.Module):
    def __init__(self, config: VAEConfig | None = None) -> None:
        super().__init__()
        self.config = config or VAEConfig()
        self.encoder = Encoder(self.config)
        self.decoder = Decoder(self.config)

    def forward(self, x: torch.Tensor, sample: bool = True
                ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Logits of the reconstruction, latent mean and log-variance."""
        mean, log_var = self.encoder(x)
        z = reparameterize(mean, log_var) if sample else mean
        return self.decoder(z), mean, log_var


def reparameterize(mean: torch.Tensor, log_var: torch.Tensor) -> torch.Tensor:
    return mean + torch.randn_like(mean) * torch.exp(0.5 * log_var)


def images_to_tensor(images: np.ndarray) -> torch.Tensor:
    """uint8 (N, H, W, 3) array -> float tensor (N, 3, H, W) in [0, 1]."""
    t = torch.as_tensor(images)
    return t.permute(0, 3, 1, 2).float().div_(255.0)


def save_checkpoint(model: BetaVAE, path: str | Path, extra: dict | None = None) -> None:
    """Weights stored as float16 (half the size; the encoder runs in float32 after loading)."""
    state = {k: v.half() if v.is_floating_point() else v for k, v in model.state_dict().items()}
    torch.save({"config": model.config.to_dict(), "state_dict": state, **(extra or {})}, path)


def load_checkpoint(path: str | Path) -> tuple[BetaVAE, dict]:
    """The model (eval mode, float32) and the checkpoint's other entries."""
    ckpt = torch.load(path, map_location="cpu", weights_only=True)
    model = BetaVAE(VAEConfig.from_dict(ckpt.pop("config")))
    model.load_state_dict({k: v.float() if v.is_floating_point() else v
                           for k, v in ckpt.pop("state_dict").items()})
    model.eval()
    return model, ckpt
