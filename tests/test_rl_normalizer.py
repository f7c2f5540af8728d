"""Running normaliser: exact statistics under batching, std floor, clipping, checkpoint round trip."""

from __future__ import annotations

import numpy as np
import torch

from lgr2_ros.rl.core.normalizer import Normalizer


def test_statistics_match_numpy_over_batches() -> None:
    rng = np.random.default_rng(0)
    data = rng.normal([1.0, -2.0, 0.0], [0.5, 3.0, 1e-4], size=(1000, 3))
    norm = Normalizer(3, eps=0.01, clip=5.0)
    for chunk in np.array_split(data, 7):
        norm.update(chunk)
    np.testing.assert_allclose(norm.mean, data.mean(0), rtol=1e-10, atol=1e-12)
    expected_std = np.maximum(data.std(0), 0.01)  # the third dimension is floored at eps
    np.testing.assert_allclose(norm.std, expected_std, rtol=1e-6)
    assert norm.std[2] == 0.01


def test_normalize_clips_and_torch_agrees_with_numpy() -> None:
    norm = Normalizer(2, eps=0.01, clip=5.0)
    norm.update(np.array([[0.0, 0.0], [2.0, 4.0]]))
    x = np.array([[1.0, 2.0], [100.0, -100.0]])
    out = norm.normalize_np(x)
    np.testing.assert_allclose(out[0], [0.0, 0.0])
    np.testing.assert_allclose(out[1], [5.0, -5.0])
    np.testing.assert_allclose(norm.normalize(torch.tensor(x, dtype=torch.float32)).numpy(), out, atol=1e-6)


def test_state_round_trip_is_exact() -> None:
    a = Normalizer(4)
    a.update(np.random.default_rng(1).normal(size=(50, 4)))
    b = Normalizer(4)
    b.load_state_dict(a.state_dict())
    assert np.array_equal(a.mean, b.mean) and np.array_equal(a.std, b.std) and a.count == b.count
