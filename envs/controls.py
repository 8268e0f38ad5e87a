"""Controllers: analog axes and buttons, and the discrete table of combinations.

Humans (keyboard, gamepad, touch) and bots speak the same language: a float32
vector ``[axis_0, ..., axis_k, button_0, ..., button_m]`` with axes in [-1, 1] and
buttons 0/1. Learners that want a ``Discrete`` space use the arena's action table,
whose rows are such vectors.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


class ControlError(ValueError):
    """Controls of the wrong shape, type or range."""


@dataclass(frozen=True)
class Controller:
    axes: tuple[str, ...]
    buttons: tuple[str, ...]

    @property
    def names(self) -> tuple[str, ...]:
        return self.axes + self.buttons

    @property
    def size(self) -> int:
        return len(self.axes) + len(self.buttons)

    @property
    def low(self) -> np.ndarray:
        return np.array([-1.0] * len(self.axes) + [0.0] * len(self.buttons), np.float32)

    @property
    def high(self) -> np.ndarray:
        return np.ones(self.size, np.float32)

    def neutral(self) -> np.ndarray:
        return np.zeros(self.size, np.float32)

    def validate(self, controls, who: str = "controls") -> np.ndarray:
        """Return controls as a float32 vector, or raise ControlError saying what is wrong."""
        try:
            raw = np.asarray(controls)
            text = raw.dtype.kind in "USaO" and _holds_text(raw)  # float32 would read "1" quietly
            c = None if text else raw.astype(np.float32, copy=False)
        except (TypeError, ValueError) as exc:
            raise ControlError(f"{who}: cannot read {controls!r} as numbers ({exc})") from None
        if text:
            raise ControlError(f"{who}: expected numbers, got text {controls!r}")
        if c.shape != (self.size,):
            raise ControlError(
                f"{who}: expected shape ({self.size},) for {list(self.names)}, got shape {c.shape}"
            )
        if not np.all(np.isfinite(c)):
            raise ControlError(f"{who}: values must be finite, got {c.tolist()}")
        lo, hi = self.low, self.high
        bad = np.flatnonzero((c < lo - 1e-6) | (c > hi + 1e-6))
        if bad.size:
            i = int(bad[0])
            raise ControlError(
                f"{who}: {self.names[i]}={c[i]:g} is out of range [{lo[i]:g}, {hi[i]:g}]"
            )
        return c


def _holds_text(raw: np.ndarray) -> bool:
    if raw.dtype.kind == "O":
        return any(isinstance(x, (str, bytes)) for x in raw.ravel())
    return True  # a str or bytes array


class ActionTable:
    """Named rows of controller values: the discrete actions of an arena."""

    def __init__(self, controller: Controller, rows: list[tuple[str, dict[str, float]]]):
        self.controller = controller
        self.names = tuple(name for name, _ in rows)
        table = np.zeros((len(rows), controller.size), np.float32)
        for i, (name, values) in enumerate(rows):
            for key, v in values.items():
                if key not in controller.names:
                    raise ValueError(f"action {name!r}: unknown control {key!r}")
                table[i, controller.names.index(key)] = v
        self.table = table
        table.setflags(write=False)

    def __len__(self) -> int:
        return len(self.names)

    def controls(self, index: int) -> np.ndarray:
        if not 0 <= int(index) < len(self.names):
            raise ControlError(f"action index {index} out of range 0..{len(self.names) - 1}")
        return self.table[int(index)]

    def nearest(self, controls: np.ndarray) -> int:
        """Index of the row closest to the given controller values (for recording)."""
        d = np.abs(self.table - np.asarray(controls, np.float32)).sum(axis=1)
        return int(np.argmin(d))
