"""The compiled texture against its numpy reference; JPEG round trip."""

from __future__ import annotations

import numpy as np
import pytest

from sim.camera import decode_jpeg, encode_jpeg
from sim.camera.texture import mucosa_albedo, value_noise
from sim.camera.texture_kernel import PALETTE, mucosa_albedo_kernel
from sim.errors import InvalidInputError, ShapeError


def test_kernel_matches_numpy_reference():
    p = np.random.default_rng(0).uniform(-0.6, 0.6, (5000, 3))
    out = np.empty_like(p)
    mucosa_albedo_kernel(p, 3, PALETTE, out)
    np.testing.assert_allclose(out, mucosa_albedo(p, 3), atol=1e-12)


def test_value_noise_is_smooth_and_spans_its_range():
    rng = np.random.default_rng(1)
    p = rng.uniform(-50, 50, (20000, 3))
    n = value_noise(p)
    assert n.min() >= 0.0 and n.max() < 1.0 and n.std() > 0.1
    step = value_noise(p + 1e-4) - n
    assert np.abs(step).max() < 1e-2  # continuous: a tiny step changes it a little


def test_jpeg_round_trip():
    rng = np.random.default_rng(2)
    img = np.clip(rng.normal(120, 10, (160, 160, 3)), 0, 255).astype(np.uint8)
    img[40:80, 40:80] = (200, 60, 50)
    data = encode_jpeg(img)
    assert data[:2] == b"\xff\xd8"
    back = decode_jpeg(data)
    assert back.shape == img.shape
    assert np.abs(back.astype(float) - img).mean() < 8.0
    with pytest.raises(InvalidInputError):
        decode_jpeg(b"not a jpeg")
    with pytest.raises(ShapeError):
        encode_jpeg(np.zeros((4, 4), dtype=np.uint8))
