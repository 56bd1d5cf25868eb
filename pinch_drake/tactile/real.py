"""Real sensor frames into the data-set format (issue 13, item 5): ``pinch-drake tactile import``.

A collection folder holds the camera frames (PNG or JPEG, any resolution of at least 240 x 135,
grey or colour) and a CSV of labels, ``labels.csv`` by default, one row per frame:

    file,z_mm,roll_deg,pitch_deg
    press_0000.png,1.73,-3.2,4.1
    free_0000.png,,,

the pose of the flat surface in the sensor frame as pinch_drake.tactile.pose defines it (z the
depth pressed into the dome, roll and pitch of the surface's normal), in the paper's units. A
row with the three pose fields empty is a no-contact frame (nothing touching: the reference and
the e_SSIM threshold come from them; at least one is needed). Each frame goes through the same
process_frame as the camera node's (process.py), so a network trained or fine-tuned on the
imported set sees what it will see at run time. The data set's ranges are the labels' own span.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from pinch_drake.output import UserError
from pinch_drake.tactile.data import TactileData
from pinch_drake.tactile.pose import PoseRanges
from pinch_drake.tactile.process import process_frame

LABEL_FIELDS = ("file", "z_mm", "roll_deg", "pitch_deg")
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg")


def _read_frame(path: Path) -> np.ndarray:
    import cv2

    if path.suffix.lower() not in IMAGE_SUFFIXES:
        raise UserError(f"{path}: not a PNG or JPEG ({', '.join(IMAGE_SUFFIXES)})")
    frame = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    if frame is None:
        raise UserError(f"{path}: OpenCV cannot read it as an image")
    try:
        return process_frame(frame)
    except ValueError as e:
        raise UserError(f"{path}: {e}") from None


def _number(text: str, where: str, field: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise UserError(f"{where}: {field} must be a number, got {text!r}") from None
    if not math.isfinite(value):
        raise UserError(f"{where}: {field} must be finite, got {text!r}")
    return value


def read_labels(folder: Path, labels: Path) -> tuple[list, list]:
    """([(file, [z m, roll rad, pitch rad]) ...] presses, [file ...] no-contact frames)."""
    if not labels.is_file():
        raise UserError(f"--labels: {labels} does not exist (a CSV with columns "
                        f"{','.join(LABEL_FIELDS)})")
    with labels.open(newline="") as f:
        reader = csv.DictReader(f)
        missing = [k for k in LABEL_FIELDS if k not in (reader.fieldnames or [])]
        if missing:
            raise UserError(f"--labels: {labels} lacks the column(s) {', '.join(missing)} "
                            f"(needs {','.join(LABEL_FIELDS)})")
        presses, free = [], []
        for line, row in enumerate(reader, start=2):
            where = f"{labels.name} line {line}"
            path = folder / (row["file"] or "").strip()
            if not row["file"] or not path.is_file():
                raise UserError(f"{where}: file {row['file']!r} is not in {folder}")
            values = [(row[k] or "").strip() for k in LABEL_FIELDS[1:]]
            if not any(values):
                free.append(path)
                continue
            if not all(values):
                raise UserError(f"{where}: give all of z_mm, roll_deg, pitch_deg (a press) or "
                                f"none (no contact), got {values}")
            z, roll, pitch = (_number(v, where, k) for v, k in zip(values, LABEL_FIELDS[1:]))
            if z <= 0:
                raise UserError(f"{where}: z_mm must be > 0 for a press, got {z}")
            presses.append((path, [z * 1e-3, math.radians(roll), math.radians(pitch)]))
    if not presses:
        raise UserError(f"--labels: {labels} lists no press (rows with z_mm, roll_deg, pitch_deg)")
    if not free:
        raise UserError(f"--labels: {labels} lists no no-contact frame (a row with the pose "
                        f"fields empty); one is needed for the reference")
    return presses, free


def import_folder(folder: str, sensor: int, labels: str | None = None) -> TactileData:
    """The folder's labelled frames as a TactileData of sensor ``sensor``."""
    root = Path(folder)
    if not root.is_dir():
        raise UserError(f"import: {folder} is not a folder")
    presses, free = read_labels(root, Path(labels) if labels else root / "labels.csv")
    images = np.stack([_read_frame(p) for p, _ in presses])
    free_images = np.stack([_read_frame(p) for p in free])
    poses = np.array([pose for _, pose in presses])
    lo, hi = poses.min(axis=0), poses.max(axis=0)
    ranges = PoseRanges(z=(lo[0], hi[0]), roll=(lo[1], hi[1]), pitch=(lo[2], hi[2]))
    config = {"sensor": sensor, "seed": None, "samples": len(poses), "ranges": ranges.to_dict(),
              "render": None, "source": str(root.resolve()), "labels": str(labels or "labels.csv")}
    return TactileData(images, poses, free_images, free_images[0], config)


def export_folder(renderer, poses: np.ndarray, free: int, folder: str, rng: np.random.Generator,
                  size: tuple[int, int] = (640, 480), quality: int = 90) -> None:
    """A collection folder in the import format from a simulated sensor, standing in for a real
    one: ``renderer``'s frames (any TacTipRenderer: another sensor id is another fabrication)
    scaled to ``size``'s width, letterboxed to its height (a 4:3 camera whose 16:9 window sees
    the dome) and written as JPEG of ``quality``, with labels.csv (``free`` no-contact rows)."""
    import cv2

    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    width, height = size

    def write(name: str, frame: np.ndarray) -> None:
        h = int(round(frame.shape[0] * width / frame.shape[1]))
        scaled = cv2.resize(frame, (width, h), interpolation=cv2.INTER_LINEAR)
        canvas = np.zeros((height, width), np.uint8)
        top = max(0, (height - h) // 2)
        canvas[top:top + min(h, height)] = scaled[:min(h, height)]
        cv2.imwrite(str(out / name), canvas, [cv2.IMWRITE_JPEG_QUALITY, quality])

    rows = []
    for k, pose in enumerate(poses):
        write(f"press_{k:05d}.jpg", renderer.render(*pose, rng))
        rows.append([f"press_{k:05d}.jpg", f"{pose[0] * 1e3:.6f}", f"{math.degrees(pose[1]):.6f}",
                     f"{math.degrees(pose[2]):.6f}"])
    for k in range(free):
        write(f"free_{k:05d}.jpg", renderer.reference(rng))
        rows.append([f"free_{k:05d}.jpg", "", "", ""])
    with (out / "labels.csv").open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(LABEL_FIELDS)
        w.writerows(rows)
