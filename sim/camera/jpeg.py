"""JPEG encoding and decoding of camera frames (Pillow's libjpeg)."""

from __future__ import annotations

import io

import numpy as np
from PIL import Image

from sim.errors import InvalidInputError, ShapeError

#: Default JPEG quality (1..95): a 160 × 160 frame is then ≈ 5–8 kB.
JPEG_QUALITY = 85


def encode_jpeg(image: np.ndarray, quality: int = JPEG_QUALITY) -> bytes:
    """The JPEG bytes of an (h, w, 3) uint8 RGB image."""
    arr = np.asarray(image)
    if arr.ndim != 3 or arr.shape[2] != 3 or arr.dtype != np.uint8:
        raise ShapeError("image", image, "an (h, w, 3) uint8 RGB array")
    if not 1 <= int(quality) <= 95:
        raise InvalidInputError("quality", quality, "a JPEG quality in [1, 95]")
    buf = io.BytesIO()
    Image.fromarray(arr, "RGB").save(buf, format="JPEG", quality=int(quality))
    return buf.getvalue()


def decode_jpeg(data: bytes) -> np.ndarray:
    """The (h, w, 3) uint8 RGB image of JPEG bytes.

    Raises:
        InvalidInputError: the bytes are not a JPEG image.
    """
    try:
        with Image.open(io.BytesIO(bytes(data))) as img:
            if img.format != "JPEG":
                raise InvalidInputError("data", data[:16], "JPEG bytes")
            return np.asarray(img.convert("RGB"))
    except (OSError, ValueError) as exc:
        raise InvalidInputError("data", bytes(data[:16]), "JPEG bytes") from exc
