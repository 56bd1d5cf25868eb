"""The tactile pipeline's scenario block, importable without torch (scenario files load it).

No ``from __future__ import annotations`` here: yaml_load_typed reads the field types.
"""

import dataclasses as dc
import typing

from pinch_drake.validation import finite_nonnegative, finite_positive, require

DEFAULT_TEST_SEED = 2021  # the held-out presses' seed (the training data's seeds are others)


@dc.dataclass
class TactileConfig:
    """Both fingertips' sensors and estimators (YAML-loadable with yaml_load_typed).

    ``gel_modulus`` [Pa] is the TacTip gel's effective Hertz modulus E*: the sensor's indentation
    at a normal force F is z = (3 F / (4 E* sqrt(R)))^(2/3), about 2 mm at the paper's f_d = 4 N.
    The plant's tip is stiffer (its penetration is ~0.2 mm), so the rendered depth comes from
    the compliant contact's force and the gel's own softness, not from the collision geometry.
    """

    camera_period: float = 1.0 / 30.0
    estimator_period: float = 0.1
    gel_modulus: float = 2.5e5
    weights: typing.List[str] = dc.field(default_factory=list)  # [] -> models/tactile/sensor<i>.pt
    range_margin: float = 0.1  # poses this far (x the range width) outside it are rejected
    seed: int = 0

    def validate(self) -> None:
        for name in ("camera_period", "estimator_period", "gel_modulus"):
            require(finite_positive(getattr(self, name)), f"tactile.{name}",
                    f"must be > 0, got {getattr(self, name)}")
        require(len(self.weights) in (0, 2), "tactile.weights",
                f"needs two files (finger 1, finger 2) or none, got {self.weights}")
        require(finite_nonnegative(self.range_margin), "tactile.range_margin",
                f"must be >= 0, got {self.range_margin}")
