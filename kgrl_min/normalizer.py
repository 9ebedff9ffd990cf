"""Running normalisation of network inputs, as the HER work does it on Fetch.

Fetch observations mix positions in metres (about 1), velocities (about 0.01 to 1) and
angles; the goal is a position. Fed raw, the few large columns dominate the first layer,
and Push and PickAndPlace learn slowly or not at all on a CPU budget. The original HER
implementation keeps a running mean and standard deviation of everything it feeds the
networks, clips the raw values to +-200, divides by the standard deviation (never by less
than ``eps``) and clips the result to +-5. This module is that normaliser, in numpy, with
its state as plain arrays so that a checkpoint can carry it and a resumed run normalises
exactly as an uninterrupted one.

The statistics are sums in float64 (``count``, ``sum``, ``sumsq``), so adding the same
rows in the same order gives the same bits; ``mean`` and ``std`` are derived from them.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

RAW_CLIP = 200.0   # the HER code's clip of raw observations before normalising
NORM_CLIP = 5.0    # ... and of the normalised values
EPS = 1e-2         # the smallest standard deviation divided by


@dataclass
class RunningNormalizer:
    """Mean and standard deviation of the rows seen so far, per column."""

    size: int
    eps: float = EPS
    raw_clip: float = RAW_CLIP
    norm_clip: float = NORM_CLIP
    count: float = 0.0
    sum: np.ndarray = field(default=None)
    sumsq: np.ndarray = field(default=None)

    def __post_init__(self):
        if isinstance(self.size, bool) or not isinstance(self.size, int) or self.size < 1:
            raise ValueError(f"a normaliser needs a positive column count, got {self.size!r}")
        if not (self.eps > 0 and self.raw_clip > 0 and self.norm_clip > 0):
            raise ValueError("eps, raw_clip and norm_clip must be positive")
        if self.sum is None:
            self.sum = np.zeros(self.size, np.float64)
        if self.sumsq is None:
            self.sumsq = np.zeros(self.size, np.float64)

    def update(self, rows: np.ndarray) -> None:
        """Add ``rows`` (shape ``(n, size)``, clipped to +-raw_clip first) to the statistics."""
        rows = np.asarray(rows, np.float64)
        if rows.ndim != 2 or rows.shape[1] != self.size:
            raise ValueError(f"expected rows of shape (n, {self.size}), got {rows.shape}")
        if not np.isfinite(rows).all():
            raise ValueError("a normaliser was given NaN or inf")
        rows = np.clip(rows, -self.raw_clip, self.raw_clip)
        self.count += rows.shape[0]
        self.sum += rows.sum(axis=0)
        self.sumsq += np.square(rows).sum(axis=0)

    @property
    def mean(self) -> np.ndarray:
        return self.sum / max(self.count, 1.0)

    @property
    def std(self) -> np.ndarray:
        # E[x^2] - E[x]^2 can come out a hair below zero in floating point
        var = np.maximum(self.sumsq / max(self.count, 1.0) - np.square(self.mean), 0.0)
        return np.maximum(np.sqrt(var), self.eps)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """``x`` normalised (float32, any leading shape, last axis ``size``)."""
        x = np.clip(np.asarray(x, np.float64), -self.raw_clip, self.raw_clip)
        z = np.clip((x - self.mean) / self.std, -self.norm_clip, self.norm_clip)
        return z.astype(np.float32)

    def state(self) -> dict[str, np.ndarray]:
        """The statistics as arrays (for a checkpoint)."""
        return {"count": np.array([self.count], np.float64), "sum": self.sum.copy(),
                "sumsq": self.sumsq.copy()}

    def load_state(self, state: dict) -> None:
        """Restore :meth:`state`; refuses arrays of another size."""
        s, q = np.asarray(state["sum"], np.float64), np.asarray(state["sumsq"], np.float64)
        if s.shape != (self.size,) or q.shape != (self.size,):
            raise ValueError(f"normaliser state of size {s.shape}, expected ({self.size},)")
        self.count = float(np.asarray(state["count"]).reshape(-1)[0])
        self.sum, self.sumsq = s.copy(), q.copy()
