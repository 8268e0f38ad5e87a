"""Named, normalised observation features (the recipe of seed 000_…).

Every observation is a flat float32 vector whose entries have names and one of
four kinds, so the numbers stay meaningful wherever they travel (datasets, UI
overlay, checkpoints):

- ``unit``:   bounded value mapped linearly to [0, 1]
- ``signed``: bounded value mapped linearly to [-1, 1]
- ``squash``: unbounded value squashed with ``2/pi * arctan(x / scale)`` into (-1, 1)
- ``flag``:   0 or 1
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

FeatureKind = Literal["unit", "signed", "squash", "flag"]
_TWO_OVER_PI = 2.0 / math.pi


@dataclass(frozen=True)
class Feature:
    name: str
    kind: FeatureKind
    doc: str = ""


def unit(x: float, lo: float, hi: float) -> float:
    """Map x in [lo, hi] linearly to [0, 1], clipping outside values."""
    v = (x - lo) / (hi - lo)
    return 0.0 if v < 0.0 else 1.0 if v > 1.0 else v


def signed(x: float, bound: float) -> float:
    """Map x in [-bound, bound] linearly to [-1, 1], clipping outside values."""
    v = x / bound
    return -1.0 if v < -1.0 else 1.0 if v > 1.0 else v


def squash(x: float, scale: float) -> float:
    """Squash an unbounded value into (-1, 1); ``scale`` maps to 0.5."""
    return _TWO_OVER_PI * math.atan(x / scale)


def flag(b: bool) -> float:
    return 1.0 if b else 0.0


def wrap_angle(a: float) -> float:
    """Wrap an angle in radians to [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


class FeatureSpec:
    """An ordered tuple of features with the bounds Gymnasium needs."""

    def __init__(self, features: list[Feature] | tuple[Feature, ...]):
        self.features = tuple(features)
        self.names = tuple(f.name for f in self.features)
        if len(set(self.names)) != len(self.names):
            raise ValueError(f"duplicate feature names in {self.names}")
        self.index = {n: i for i, n in enumerate(self.names)}
        self.low = np.array([-1.0 if f.kind in ("signed", "squash") else 0.0 for f in self.features], np.float32)
        self.high = np.ones(len(self.features), np.float32)

    def __len__(self) -> int:
        return len(self.features)

    def as_dict(self, obs: np.ndarray) -> dict[str, float]:
        return {n: float(v) for n, v in zip(self.names, obs)}
