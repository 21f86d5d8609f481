"""A tiny numpy rasteriser for 2-D parameter-space pictures (landscape, samples, Gaussian ellipses).

It needs no plotting library, so ``render()`` works wherever the env does and costs about a millisecond.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

Colour = tuple[int, int, int]
#: Anchor colours of the landscape's colour map, from the lowest to the highest value.
_COLOUR_MAP = np.array([[48, 18, 59], [40, 120, 200], [60, 200, 120], [240, 220, 60]], dtype=np.float64)
SAMPLE_COLOUR: Colour = (20, 20, 20)
ELLIPSE_COLOURS: tuple[Colour, ...] = ((230, 30, 30), (255, 140, 0), (250, 250, 250))
MARK_COLOUR: Colour = (255, 255, 255)


def colour_map(values: np.ndarray) -> np.ndarray:
    """Map values in [0, 1] to RGB by piecewise-linear interpolation of the anchor colours."""
    positions = np.clip(values, 0.0, 1.0) * (len(_COLOUR_MAP) - 1)
    lower = np.minimum(positions.astype(int), len(_COLOUR_MAP) - 2)
    fraction = (positions - lower)[..., None]
    return (_COLOUR_MAP[lower] * (1 - fraction) + _COLOUR_MAP[lower + 1] * fraction).astype(np.uint8)


def ellipse_points(
    mean: np.ndarray, cov: np.ndarray, n_sigma: float = 2.0, n_points: int = 240
) -> np.ndarray:
    """Points on the n-σ contour of a 2-D Gaussian."""
    angles = np.linspace(0.0, 2.0 * np.pi, n_points)
    circle = np.column_stack([np.cos(angles), np.sin(angles)])
    eigvals, eigvecs = np.linalg.eigh(0.5 * (cov + cov.T))
    return mean + n_sigma * (circle * np.sqrt(np.maximum(eigvals, 0.0))) @ eigvecs.T


class CanvasRenderer:
    """Draws on a square picture of the region ``[-extent, extent]²`` around ``centre``."""

    def __init__(self, background: np.ndarray, extent: float, centre: np.ndarray | None = None) -> None:
        self.background = background
        self.size = background.shape[0]
        self.extent = float(extent)
        self.centre = np.zeros(2) if centre is None else np.asarray(centre, dtype=np.float64)

    @classmethod
    def for_function(
        cls, function: Callable[[np.ndarray], np.ndarray], extent: float, size: int = 256
    ) -> CanvasRenderer:
        """A renderer whose background is ``function`` (vectorised over (n, 2) points) as a heat map."""
        axis = np.linspace(-extent, extent, size)
        grid_x, grid_y = np.meshgrid(axis, axis[::-1])
        values = function(np.column_stack([grid_x.ravel(), grid_y.ravel()])).reshape(size, size)
        spread = np.ptp(values)
        normalised = (values - values.min()) / spread if spread > 0 else np.zeros_like(values)
        return cls(colour_map(normalised), extent)

    def to_pixels(self, points: np.ndarray) -> np.ndarray:
        """Row/column pixel indices of 2-D points (may fall outside the picture)."""
        scale = (self.size - 1) / (2.0 * self.extent)
        relative = np.atleast_2d(points) - self.centre
        cols = np.rint((relative[:, 0] + self.extent) * scale).astype(int)
        rows = np.rint((self.extent - relative[:, 1]) * scale).astype(int)
        return np.column_stack([rows, cols])

    def _paint(self, image: np.ndarray, points: np.ndarray, colour: Colour, radius: int) -> None:
        pixels = self.to_pixels(points)
        for d_row in range(-radius, radius + 1):
            for d_col in range(-radius, radius + 1):
                rows, cols = pixels[:, 0] + d_row, pixels[:, 1] + d_col
                inside = (rows >= 0) & (rows < self.size) & (cols >= 0) & (cols < self.size)
                image[rows[inside], cols[inside]] = colour

    def draw(
        self,
        samples: np.ndarray | None = None,
        ellipses: Sequence[tuple[np.ndarray, np.ndarray]] = (),
        marks: np.ndarray | None = None,
        ellipse_colours: Sequence[Colour] = ELLIPSE_COLOURS,
    ) -> np.ndarray:
        """The background with samples (dots), 2-σ ellipses and marks (e.g. the optima) drawn on it."""
        image = self.background.copy()
        if samples is not None and len(samples):
            self._paint(image, samples, SAMPLE_COLOUR, 1)
        for index, (mean, cov) in enumerate(ellipses):
            colour = ellipse_colours[min(index, len(ellipse_colours) - 1)]
            self._paint(image, ellipse_points(np.asarray(mean)[:2], np.asarray(cov)[:2, :2]), colour, 1)
        if marks is not None:
            self._paint(image, marks, MARK_COLOUR, 2)
        return image
