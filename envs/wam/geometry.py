"""Geometry of the bottle task, shared by the env (:mod:`envs.wam.bottles`) and the physics scene
(:mod:`envs.wam.sim`), so that imports run one way: ``bottles → sim → geometry`` and ``bottles → geometry``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from envs import checks
from envs.wam.model import TOOL_RADIUS

#: Bottle colours in PyBullet (RGBA): standing, and down (drawn by the kinematic backend's replay).
BOTTLE_RGBA = (0.2, 0.45, 0.9, 1.0)
DOWN_RGBA = (0.85, 0.15, 0.15, 1.0)


@dataclass(frozen=True)
class BottleLayout:
    """Geometry of the bottle task in world coordinates (metres, kilograms).

    The table top is the plane z = 0 and the robot stands on it at the origin. Defaults: two 0.5 l
    water bottles on the line from ``start`` to ``goal``; the tool tip moves at ``tool_height``, below
    the bottles' tops and above their centres of mass, so touching one pushes it over.

    Every field is checked on construction (``ValueError``/``TypeError`` naming the field): finite
    positive sizes, ``0 < reach[0] < reach[1]``, ``start`` and ``goal`` distinct and both reachable (inside
    the reach annulus and in front of ``front``), bottle fractions strictly between 0 and 1 and distinct,
    and ``tool_height`` below the bottles' tops.
    """

    start: tuple[float, float] = (0.5, -0.35)
    goal: tuple[float, float] = (0.5, 0.35)
    #: Where the bottles stand, as fractions of the way from start to goal.
    bottle_fractions: tuple[float, ...] = (0.3, 0.7)
    bottle_radius: float = 0.0325
    bottle_height: float = 0.2
    bottle_mass: float = 0.5
    tool_radius: float = TOOL_RADIUS
    tool_height: float = 0.10
    table_size: tuple[float, float, float] = (1.0, 1.4, 0.05)
    table_center: tuple[float, float] = (0.45, 0.0)
    #: Radial range (around the robot's base axis) in which the tool tip can be placed, tool down, at
    #: ``tool_height``; commanded paths are clipped into it (the arm is 0.85 m long at full stretch).
    reach: tuple[float, float] = (0.3, 0.8)
    #: The tool stays in front of the robot (world x at least this, before the radial clip), so a wild
    #: path never wraps around the base, whose joint cannot follow it (±2.6 rad).
    front: float = 0.2

    def __post_init__(self) -> None:
        for name in ("bottle_radius", "bottle_height", "bottle_mass", "tool_radius", "tool_height"):
            checks.real(name, getattr(self, name), 0.0, 10.0, strict_low=True)
        for k, size in enumerate(checks.point("table_size", self.table_size, 3)):
            checks.real(f"table_size[{k}]", size, 0.0, 10.0, strict_low=True)
        checks.point("table_center", self.table_center, 2)
        checks.real("front", self.front, -1.0, 1.0)
        low, high = checks.point("reach", self.reach, 2)
        if not 0.0 < low < high <= 1.0:
            raise ValueError(f"reach must be (low, high) with 0 < low < high <= 1 m, got {self.reach!r}")
        if self.tool_height >= self.bottle_height:
            raise ValueError(
                f"tool_height ({self.tool_height}) must be below bottle_height ({self.bottle_height}),"
                " or the tool passes over the bottles"
            )
        fractions = self.bottle_fractions
        if isinstance(fractions, (str, bytes)) or not isinstance(fractions, (tuple, list, np.ndarray)):
            raise TypeError(f"bottle_fractions must be a sequence of numbers, got {fractions!r}")
        values = [
            checks.real(f"bottle_fractions[{k}]", f, 0.0, 1.0, strict_low=True)
            for k, f in enumerate(fractions)
        ]
        if not values or max(values) >= 1.0 or len(set(values)) != len(values):
            raise ValueError(f"bottle_fractions must be distinct numbers in (0, 1), got {fractions!r}")
        for name in ("start", "goal"):
            self._check_reachable(name, np.asarray(checks.point(name, getattr(self, name), 2)))
        if np.linalg.norm(np.subtract(self.goal, self.start)) < 1e-3:
            raise ValueError(
                f"start and goal must be at least 1 mm apart, got {self.start!r} and {self.goal!r}"
            )

    def _check_reachable(self, name: str, xy: np.ndarray) -> None:
        radius = float(np.hypot(*xy))
        low, high = self.reach
        if not (low <= radius <= high and xy[0] >= self.front):
            raise ValueError(
                f"{name} {tuple(xy)} is out of the robot's reach: need {low} <= |xy| <= {high} m"
                f" and x >= front = {self.front} m (|xy| = {radius:.3f})"
            )

    @property
    def bottle_positions(self) -> np.ndarray:
        """``(n_bottles, 2)`` world xy of the bottle centres."""
        start, goal = np.asarray(self.start), np.asarray(self.goal)
        return np.array([start + f * (goal - start) for f in self.bottle_fractions])


def make_layout(layout: BottleLayout | Mapping[str, Any] | None) -> BottleLayout:
    """A :class:`BottleLayout` from None (the defaults), itself, or a mapping of its fields (YAML)."""
    if layout is None or isinstance(layout, BottleLayout):
        return layout or BottleLayout()
    if not isinstance(layout, Mapping):
        raise TypeError(f"layout must be a BottleLayout or a mapping of its fields, got {layout!r}")
    names = {f.name for f in dataclasses.fields(BottleLayout)}
    unknown = sorted(set(map(str, layout)) - names)
    if unknown:
        raise ValueError(f"unknown layout field(s): {', '.join(unknown)} (known: {', '.join(sorted(names))})")
    return BottleLayout(
        **{key: tuple(value) if isinstance(value, list) else value for key, value in layout.items()}
    )
