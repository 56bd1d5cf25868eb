"""Training a pose network on a collected data set: MSE on range-scaled targets, Adam, the
dense-weight L1/L2 penalties of Table tbl:deepcnn, learning-rate halving on plateaus and early
stopping on the validation loss (the best epoch's weights are kept)."""

from __future__ import annotations

import dataclasses as dc
import time

import numpy as np
import torch

from pinch_drake.tactile.contact import calibrate_threshold, e_ssim
from pinch_drake.tactile.data import TactileData
from pinch_drake.tactile.model import NetConfig, PoseModel, PoseNet, to_input

CALIBRATION_FRAMES = 300  # contact frames used to place the e_SSIM threshold
# NetConfig fields that fine-tuning takes from the given config (the rest: the start model's).
TRAINING_FIELDS = ("batch_size", "learning_rate", "max_epochs", "patience", "max_minutes")


@dc.dataclass
class History:
    train_loss: list = dc.field(default_factory=list)
    val_loss: list = dc.field(default_factory=list)
    best_epoch: int = 0
    wall_time_s: float = 0.0
    stopped: str = ""


def _penalty(net: PoseNet, config: NetConfig) -> torch.Tensor:
    weights = net.dense_weights()
    return (config.l1 * sum(w.abs().sum() for w in weights)
            + config.l2 * sum(w.square().sum() for w in weights))


def _loss(net: PoseNet, x: torch.Tensor, y: torch.Tensor, batch: int = 256) -> float:
    net.eval()
    with torch.inference_mode():
        total = sum(torch.nn.functional.mse_loss(net(x[k:k + batch]), y[k:k + batch],
                                                 reduction="sum").item()
                    for k in range(0, len(x), batch))
    return total / y.numel()


def ssim_threshold(data: TactileData, indices: np.ndarray) -> float:
    """The e_SSIM threshold that separates the training presses from the no-contact frames."""
    contact = [e_ssim(data.images[k], data.reference) for k in indices[:CALIBRATION_FRAMES]]
    free = [e_ssim(image, data.reference) for image in data.free_images]
    return calibrate_threshold(np.array(contact), np.array(free))


def train(data: TactileData, config: NetConfig, seed: int = 0, progress: bool = False,
          report=None, start: PoseModel | None = None) -> tuple[PoseModel, History]:
    """Trains on ``data``'s training split (split and initialised by ``seed``).

    ``report(epoch, val_loss)`` is called after each epoch (Optuna's pruning hook); it may raise.
    ``start``: fine-tune that model (its architecture, weights and pose ranges; ``config``
    gives the training settings) instead of a new network on the data's ranges. The result's
    reference frame and e_SSIM threshold are always the data's sensor's.
    """
    from tqdm import tqdm

    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    train_idx, val_idx = data.split(seed)
    ranges = data.ranges if start is None else start.ranges
    x_train, x_val = to_input(data.images[train_idx]), to_input(data.images[val_idx])
    y = torch.from_numpy(ranges.scale(data.poses)).float()
    y_train, y_val = y[train_idx], y[val_idx]
    if start is None:
        net = PoseNet(config)
    else:
        net = PoseNet(start.config)
        net.load_state_dict(start.net.state_dict())
        config = dc.replace(start.config, **{k: getattr(config, k) for k in TRAINING_FIELDS})
    # Channels-last convolutions: 1.48 x less CPU per training step (batch 32, one thread,
    # 73 against 108 ms, interleaved A/B; docs/tactile_robustness.md). Inference keeps the
    # default layout.
    net = net.to(memory_format=torch.channels_last)
    optimizer = torch.optim.Adam(net.parameters(), lr=config.learning_rate)
    plateau = torch.optim.lr_scheduler.ReduceLROnPlateau(optimizer, factor=0.5,
                                                         patience=max(1, config.patience // 3))
    history, best, best_state = History(), np.inf, None
    start = time.perf_counter()
    bar = tqdm(range(config.max_epochs), desc=f"sensor {data.sensor}", disable=not progress,
               unit="epoch")
    for epoch in bar:
        net.train()
        order = torch.from_numpy(rng.permutation(len(x_train)))
        total = 0.0
        for k in range(0, len(order), config.batch_size):
            batch = order[k:k + config.batch_size]
            optimizer.zero_grad()
            mse = torch.nn.functional.mse_loss(net(x_train[batch]), y_train[batch])
            (mse + _penalty(net, config)).backward()
            optimizer.step()
            total += mse.item() * len(batch)
        history.train_loss.append(total / len(order))
        val = _loss(net, x_val, y_val)
        history.val_loss.append(val)
        plateau.step(val)
        if val < best:
            best, history.best_epoch = val, epoch
            best_state = {k: v.clone() for k, v in net.state_dict().items()}
        bar.set_postfix(train=f"{history.train_loss[-1]:.2e}", val=f"{val:.2e}")
        if report is not None:
            report(epoch, val)
        if epoch - history.best_epoch >= config.patience:
            history.stopped = f"early stop: no better validation loss for {config.patience} epochs"
            break
        if time.perf_counter() - start > 60 * config.max_minutes:
            history.stopped = f"time limit of {config.max_minutes:g} min"
            break
    else:
        history.stopped = f"{config.max_epochs} epochs"
    history.wall_time_s = time.perf_counter() - start
    net.load_state_dict(best_state)
    net = net.to(memory_format=torch.contiguous_format)
    model = PoseModel(net, config, ranges, data.sensor, data.reference,
                      ssim_threshold(data, train_idx))
    return model, history
