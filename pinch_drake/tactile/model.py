"""The pose network of Table tbl:deepcnn and the file it is shipped in.

A stack of ``conv_layers`` blocks (3x3 convolution, batch norm, ELU, then a 2x downsampling by
max-pooling as in the paper's network, or by a stride-2 convolution in the CPU-sized default),
``dense_layers`` ELU layers of ``dense_units`` with dropout, and a linear output of the three pose
components scaled to [-1, 1] by the trained ranges. L1 and L2 penalties apply to the dense
weights, as in Table tbl:deepcnn.
"""

from __future__ import annotations

import dataclasses as dc
from pathlib import Path

import numpy as np
import torch
from torch import nn

from pinch_drake.resources import ResourceError, model_path
from pinch_drake.tactile.pose import PoseRanges
from pinch_drake.tactile.render import PROCESSED_SIZE


@dc.dataclass(frozen=True)
class NetConfig:
    """Architecture and training hyperparameters: Table tbl:deepcnn's fields and a few more."""

    conv_layers: int = 5
    filters: int = 16
    downsample: str = "stride"  # "stride" | "maxpool"
    dense_layers: int = 2
    dense_units: int = 64
    dropout: float = 0.01
    l1: float = 1e-6
    l2: float = 1e-5
    batch_size: int = 32
    learning_rate: float = 2e-3
    max_epochs: int = 60
    patience: int = 8
    max_minutes: float = 14.0

    def __post_init__(self):
        if self.downsample not in ("stride", "maxpool"):
            raise ValueError(f"downsample: 'stride' or 'maxpool', got {self.downsample!r}")


CONFIGS = {
    "paper": NetConfig(conv_layers=5, filters=256, downsample="maxpool", dense_layers=2,
                       dense_units=64, dropout=0.01, l1=1e-4, l2=1e-2, batch_size=16,
                       learning_rate=1e-4, max_epochs=200, patience=25, max_minutes=600.0),
    "default": NetConfig(),
}


class PoseNet(nn.Module):
    """(B, 1, 135, 240) float images in [0, 1] -> (B, 3) scaled poses."""

    def __init__(self, config: NetConfig):
        super().__init__()
        layers, channels = [], 1
        width, height = PROCESSED_SIZE
        for _ in range(config.conv_layers):
            stride = 2 if config.downsample == "stride" else 1
            layers += [nn.Conv2d(channels, config.filters, 3, stride=stride, padding=1, bias=False),
                       nn.BatchNorm2d(config.filters), nn.ELU()]
            if config.downsample == "maxpool":
                layers.append(nn.MaxPool2d(2, ceil_mode=True))
            channels = config.filters
            width, height = (width + 1) // 2, (height + 1) // 2
        self.features = nn.Sequential(*layers, nn.Flatten())
        dense, inputs = [], channels * width * height
        for _ in range(config.dense_layers):
            dense += [nn.Linear(inputs, config.dense_units), nn.ELU(), nn.Dropout(config.dropout)]
            inputs = config.dense_units
        self.dense = nn.Sequential(*dense)
        self.head = nn.Linear(inputs, 3)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.head(self.dense(self.features(x)))

    def dense_weights(self) -> list[torch.Tensor]:
        return [m.weight for m in self.dense if isinstance(m, nn.Linear)]


def to_input(images: np.ndarray) -> torch.Tensor:
    """uint8 (B, 135, 240) or (135, 240) -> float (B, 1, 135, 240) in [0, 1]."""
    x = torch.from_numpy(np.ascontiguousarray(images)).float().div_(255.0)
    return x.reshape(-1, 1, *x.shape[-2:])


class PoseModel:
    """A trained network with what it needs at run time: its ranges, sensor, reference frame and
    e_SSIM threshold. ``predict`` maps one processed image to [z, roll, pitch] (SI)."""

    def __init__(self, net: PoseNet, config: NetConfig, ranges: PoseRanges, sensor: int,
                 reference: np.ndarray, ssim_threshold: float, info: dict | None = None):
        self.net, self.config, self.ranges, self.sensor = net.eval(), config, ranges, sensor
        self.reference, self.ssim_threshold = reference, ssim_threshold
        self.info = info or {}

    def predict(self, images: np.ndarray) -> np.ndarray:
        """Poses (B, 3) for processed images (B, 135, 240); a single image gives shape (3,)."""
        with torch.inference_mode():
            scaled = self.net(to_input(images)).numpy().astype(float)
        poses = self.ranges.unscale(scaled)
        return poses[0] if images.ndim == 2 else poses

    def save(self, path: str) -> None:
        torch.save({"state_dict": self.net.state_dict(), "config": dc.asdict(self.config),
                    "ranges": self.ranges.to_dict(), "sensor": self.sensor,
                    "reference": torch.from_numpy(self.reference.copy()),
                    "ssim_threshold": self.ssim_threshold, "info": self.info}, path)

    @classmethod
    def load(cls, path: str) -> "PoseModel":
        """The model saved at ``path``; ResourceError (one line naming the file and what a
        valid one is) for a file that is not one: truncated, junk, another program's, or a
        network whose weights do not fit its own config."""
        try:
            saved = torch.load(path, map_location="cpu", weights_only=True)
            config = NetConfig(**saved["config"])
            net = PoseNet(config)
            net.load_state_dict(saved["state_dict"])
            return cls(net, config, PoseRanges.from_dict(saved["ranges"]), int(saved["sensor"]),
                       saved["reference"].numpy(), float(saved["ssim_threshold"]),
                       saved["info"])
        except Exception as e:  # noqa: BLE001 (torch.load raises anything from EOFError up)
            reason = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
            raise ResourceError(
                f"tactile weights {path}: not a pose-network file ({type(e).__name__}: "
                f"{reason[:120]}); valid: a .pt written by `pinch-drake tactile train` or "
                f"`tactile finetune`, e.g. models/tactile/sensor1.pt") from None


def shipped_weights(sensor: int) -> Path:
    """models/tactile/sensor<i>.pt, or an error naming the command that makes it."""
    try:
        return model_path(f"tactile/sensor{sensor}.pt")
    except ResourceError:
        raise ResourceError(
            f"no shipped weights for tactile sensor {sensor} (models/tactile/sensor{sensor}.pt); "
            f"make them with `pinch-drake tactile collect --sensor {sensor} --out DIR` and "
            f"`pinch-drake tactile train --sensor {sensor} --data DIR "
            f"--out models/tactile/sensor{sensor}.pt`") from None


def _bundled_dir() -> Path:
    return shipped_weights(1).parent


def load_model(sensor: int, path: str | None = None) -> PoseModel:
    """The model at ``path`` (a file, or a name under models/tactile/), or the shipped one for the
    sensor; a missing file's error names the command that makes it."""
    if path is None:
        path = shipped_weights(sensor)
    elif not Path(path).is_file() and (_bundled_dir() / path).is_file():
        path = _bundled_dir() / path
    elif not Path(path).is_file():
        raise ResourceError(f"tactile weights file not found: {path} (make it with "
                            f"`pinch-drake tactile train --sensor {sensor} --out {path}`)")
    model = PoseModel.load(str(path))
    if model.sensor != sensor:
        raise ResourceError(f"tactile weights {path}: they are for tactile sensor "
                            f"{model.sensor}, not {sensor}; valid: sensor{sensor}*.pt")
    return model
