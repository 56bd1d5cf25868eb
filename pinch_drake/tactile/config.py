"""The tactile pipeline's scenario block, importable without torch (scenario files load it).

No ``from __future__ import annotations`` here: yaml_load_typed reads the field types.
"""

import dataclasses as dc
import typing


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
