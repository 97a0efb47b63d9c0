"""Per-dimension min–max normalisation to [-1, 1] (DP3's LinearNormalizer, "limits" mode).

x_n = 2 (x - min) / (max - min) - 1. A dimension whose range is below 1e-4 (e.g. a constant
gripper) is widened to [centre - w, centre + w] when fitted, so the stored min/max are always
usable in the plain formula. Inputs (points, proprio) use w = 1 (the formula maps the dimension to
x - centre; DP3 maps it to x - min). Actions use w = 5e-5 (`ACTION_FLAT_HALF_WIDTH`): a dimension
the demonstrations hold constant comes out of the sampler within 5e-5 of its value instead of
carrying up to one unit of sampling noise (the four constant quaternion outputs gave 2-22 degrees).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

RANGE_EPS = 1e-4
INPUT_FLAT_HALF_WIDTH = 1.0
ACTION_FLAT_HALF_WIDTH = 5e-5


@dataclass
class MinMax:
    min: np.ndarray
    max: np.ndarray

    @staticmethod
    def fit(x: np.ndarray, flat_half_width: float = INPUT_FLAT_HALF_WIDTH) -> "MinMax":
        x = x.reshape(-1, x.shape[-1]).astype(np.float64)
        lo, hi = x.min(axis=0), x.max(axis=0)
        flat = (hi - lo) < RANGE_EPS
        centre = (hi + lo) / 2
        lo = np.where(flat, centre - flat_half_width, lo)
        hi = np.where(flat, centre + flat_half_width, hi)
        return MinMax(lo.astype(np.float32), hi.astype(np.float32))

    def normalise(self, x: np.ndarray) -> np.ndarray:
        return (2.0 * (x - self.min) / (self.max - self.min) - 1.0).astype(np.float32)

    def unnormalise(self, x):
        """Works on numpy arrays and torch tensors."""
        lo, hi = self.min, self.max
        try:
            import torch

            if isinstance(x, torch.Tensor):
                lo, hi = torch.as_tensor(lo, dtype=x.dtype), torch.as_tensor(hi, dtype=x.dtype)
        except ImportError:  # pragma: no cover
            pass
        return (x + 1.0) / 2.0 * (hi - lo) + lo

    def to_json(self) -> dict:
        return {"min": [float(v) for v in self.min], "max": [float(v) for v in self.max]}

    @staticmethod
    def from_json(d: dict) -> "MinMax":
        return MinMax(np.asarray(d["min"], dtype=np.float32), np.asarray(d["max"], dtype=np.float32))
