"""The shipped networks (models/tactile/sensor<i>.pt) on held-out presses; the named configs."""

import json

import numpy as np
import pytest
import torch

from pinch_drake.resources import model_path
from pinch_drake.tactile.data import collect
from pinch_drake.tactile.evaluate import evaluate
from pinch_drake.tactile.model import CONFIGS, PoseNet, load_model
from pinch_drake.tactile.render import RenderConfig

# Table tbl:performance, sensor 1. With 300 presses the MAE's standard error is about 5 % of its
# value, so the check allows 10 % (two standard errors) over the target.
TARGETS = {"z_mm": 0.05, "roll_deg": 0.22, "pitch_deg": 0.18}
SAMPLING_ALLOWANCE = 1.10
HELD_OUT_SEED = 31337


@pytest.mark.slow
@pytest.mark.parametrize("sensor", [1, 2])
def test_shipped_weights_meet_the_papers_accuracy(sensor):
    model = load_model(sensor)
    assert model.info["data"]["seed"] != HELD_OUT_SEED
    data = collect(sensor, 300, HELD_OUT_SEED, model.ranges,
                   RenderConfig(**model.info["data"]["render"]))
    figures, predicted = evaluate(model, data)
    for key, target in TARGETS.items():
        assert figures["mae"][key] <= SAMPLING_ALLOWANCE * target, (key, figures["mae"])
    assert figures["contact"]["error_rate"] == 0.0
    assert figures["contact"]["e_ssim_free_max"] < model.ssim_threshold
    assert predicted.shape == (300, 3)


@pytest.mark.parametrize("sensor", [1, 2])
def test_shipped_weights_record_how_they_were_made(sensor):
    info = json.loads(model_path(f"tactile/sensor{sensor}.json").read_text())
    assert info["command"].startswith(f"pinch-drake tactile train --sensor {sensor}")
    assert info["data"]["sensor"] == sensor and "seed" in info["data"]
    assert info["tune"]["best_params"] and info["train_time_s"] <= 15 * 60
    assert model_path(f"tactile/sensor{sensor}.pt").stat().st_size < 3e6


def test_each_sensor_needs_its_own_network():
    """Sensor 1's network reads sensor 2's presses worse than sensor 2's own network does."""
    one, two = load_model(1), load_model(2)
    data = collect(2, 100, HELD_OUT_SEED, two.ranges, RenderConfig(**two.info["data"]["render"]))
    own = np.abs(two.predict(data.images) - data.poses).mean(axis=0)
    other = np.abs(one.predict(data.images) - data.poses).mean(axis=0)
    assert np.all(other > 1.5 * own), (own, other)


def test_paper_config_is_table_deepcnn():
    c = CONFIGS["paper"]
    assert (c.conv_layers, c.filters, c.dense_layers, c.dense_units) == (5, 256, 2, 64)
    assert (c.dropout, c.l1, c.l2, c.batch_size) == (0.01, 1e-4, 1e-2, 16)
    net = PoseNet(c)
    assert sum(isinstance(m, torch.nn.Conv2d) for m in net.modules()) == 5
    assert all(m.out_channels == 256 for m in net.modules() if isinstance(m, torch.nn.Conv2d))
    assert all(isinstance(m, torch.nn.ELU) for m in net.dense if not isinstance(
        m, (torch.nn.Linear, torch.nn.Dropout)))
    with torch.inference_mode():
        assert net.eval()(torch.zeros(1, 1, 135, 240)).shape == (1, 3)
