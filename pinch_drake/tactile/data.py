"""Labelled tactile data, collected as the paper did: random poses in ranges, one set per sensor.

A data set holds processed 240 x 135 images with their poses [z, roll, pitch] (SI), no-contact
frames (for the e_SSIM threshold), the sensor's processed reference frame and the configuration
that generated it. It is stored compressed as ``DIR/tactile.npz`` plus ``DIR/tactile.json``.
"""

from __future__ import annotations

import dataclasses as dc
import json
from pathlib import Path

import numpy as np

from pinch_drake.output import UserError, write_atomically, write_json
from pinch_drake.tactile.augment import Randomiser
from pinch_drake.tactile.pose import PoseRanges
from pinch_drake.tactile.process import process_frame
from pinch_drake.tactile.render import RenderConfig, TacTipRenderer

DATA_FILE, CONFIG_FILE = "tactile.npz", "tactile.json"
VAL_FRACTION = 0.15


@dc.dataclass
class TactileData:
    images: np.ndarray  # (N, 135, 240) uint8
    poses: np.ndarray  # (N, 3) [z m, roll rad, pitch rad]
    free_images: np.ndarray  # (M, 135, 240) uint8, no contact
    reference: np.ndarray  # (135, 240) uint8
    config: dict  # sensor, seed, samples, ranges, render

    @property
    def sensor(self) -> int:
        return int(self.config["sensor"])

    @property
    def ranges(self) -> PoseRanges:
        return PoseRanges.from_dict(self.config["ranges"])

    def check_splittable(self) -> None:
        """UserError unless the set has a press for training and one for validation."""
        if len(self.poses) < 2:
            raise UserError(f"a data set of {len(self.poses)} press(es) cannot be split into a "
                            "training and a validation set: give at least 2 (--samples)")

    def split(self, seed: int) -> tuple[np.ndarray, np.ndarray]:
        """Indices (train, validation), shuffled by ``seed``."""
        self.check_splittable()
        order = np.random.default_rng(seed).permutation(len(self.poses))
        n_val = max(1, int(round(VAL_FRACTION * len(order))))
        return order[n_val:], order[:n_val]


def collect(sensor: int, samples: int, seed: int, ranges: PoseRanges = PoseRanges(),
            render: RenderConfig = RenderConfig(), progress: bool = False,
            augment: Randomiser | None = None) -> TactileData:
    """Renders and processes ``samples`` random labelled presses of sensor ``sensor``.

    ``augment``: domain randomisation (augment.Randomiser) of each press's raw frame before
    processing, drawn from its own stream (seed, sensor, 3), so the poses and the camera noise
    are those of the same collection without it. The reference and no-contact frames are not
    altered."""
    from tqdm import tqdm

    renderer = TacTipRenderer(sensor, render)
    rng = np.random.default_rng([seed, sensor])
    draw = np.random.default_rng([seed, sensor, 3])
    poses = ranges.sample(rng, samples)
    reference = process_frame(renderer.reference(rng))
    images = np.empty((samples,) + reference.shape, np.uint8)
    for k in tqdm(range(samples), desc=f"sensor {sensor}", disable=not progress, unit="frame"):
        frame = renderer.render(*poses[k], rng)
        images[k] = process_frame(frame if augment is None else augment(frame, draw))
    free = np.stack([process_frame(renderer.reference(rng)) for _ in range(max(10, samples // 10))])
    config = {"sensor": sensor, "seed": seed, "samples": samples, "ranges": ranges.to_dict(),
              "render": dc.asdict(render)}
    if augment is not None:
        config["augment"] = augment.to_dict()
    return TactileData(images, poses, free, reference, config)


def save(data: TactileData, folder: str) -> None:
    out = Path(folder)
    if out.exists() and not out.is_dir():
        raise UserError(f"--out: {folder} is a file, not a folder")
    out.mkdir(parents=True, exist_ok=True)
    write_atomically(str(out / DATA_FILE), lambda tmp: np.savez_compressed(
        tmp, images=data.images, poses=data.poses, free_images=data.free_images,
        reference=data.reference))
    write_json(str(out / CONFIG_FILE), data.config)


def load(folder: str) -> TactileData:
    path = Path(folder)
    if not (path / DATA_FILE).is_file() or not (path / CONFIG_FILE).is_file():
        raise UserError(f"--data: {folder} holds no {DATA_FILE} and {CONFIG_FILE} "
                        f"(make them with `pinch-drake tactile collect --out {folder}`)")
    with np.load(path / DATA_FILE) as f:
        arrays = {k: f[k] for k in ("images", "poses", "free_images", "reference")}
    return TactileData(config=json.loads((path / CONFIG_FILE).read_text()), **arrays)
