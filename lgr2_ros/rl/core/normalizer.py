"""Running mean/std observation normaliser (the HER baselines' normaliser, appendix A.1).

Statistics are accumulated in float64 as sum, sum of squares and count, so they are
exact under any order of updates and survive a checkpoint bit for bit. ``eps`` is a
floor on the standard deviation (``norm_eps``) and outputs are clipped to ``clip``
(``norm_clip``).
"""

from __future__ import annotations

import numpy as np
import torch


class Normalizer:
    def __init__(self, size: int, eps: float = 0.01, clip: float = 5.0) -> None:
        self.size = size
        self.eps = eps
        self.clip = clip
        self.sum = np.zeros(size, np.float64)
        self.sumsq = np.zeros(size, np.float64)
        self.count = 0
        self.mean = np.zeros(size, np.float64)
        self.std = np.ones(size, np.float64)
        self._mean_t = torch.zeros(size)
        self._std_t = torch.ones(size)

    def update(self, x: np.ndarray) -> None:
        """Add a batch (..., size) of samples and refresh mean/std."""
        x = np.asarray(x, np.float64).reshape(-1, self.size)
        self.sum += x.sum(0)
        self.sumsq += np.square(x).sum(0)
        self.count += x.shape[0]
        self._refresh()

    def _refresh(self) -> None:
        n = max(self.count, 1)
        self.mean = self.sum / n
        var = np.maximum(self.sumsq / n - np.square(self.mean), 0.0)
        self.std = np.sqrt(np.maximum(np.square(self.eps), var))
        self._mean_t = torch.as_tensor(self.mean, dtype=torch.float32)
        self._std_t = torch.as_tensor(self.std, dtype=torch.float32)

    def normalize_np(self, x: np.ndarray) -> np.ndarray:
        return np.clip((x - self.mean) / self.std, -self.clip, self.clip)

    def normalize(self, x: torch.Tensor) -> torch.Tensor:
        return ((x - self._mean_t) / self._std_t).clamp_(-self.clip, self.clip)

    def state_dict(self) -> dict:
        return {
            "sum": self.sum.copy(),
            "sumsq": self.sumsq.copy(),
            "count": self.count,
            "eps": self.eps,
            "clip": self.clip,
        }

    def load_state_dict(self, state: dict) -> None:
        self.sum = np.asarray(state["sum"], np.float64).copy()
        self.sumsq = np.asarray(state["sumsq"], np.float64).copy()
        self.count = int(state["count"])
        self.eps = float(state["eps"])
        self.clip = float(state["clip"])
        self._refresh()
