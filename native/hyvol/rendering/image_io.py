"""Writing rendered frames: .npy (the float32 array), .exr (linear float RGBA), .png (sRGB, 8 bit)."""
from __future__ import annotations

import os

import numpy as np

from ..errors import OutputError
from ..files import atomic_write

IMAGE_EXTS = (".npy", ".exr", ".png")


def check_out(path) -> str:
    ext = os.path.splitext(str(path))[1].lower()
    if ext not in IMAGE_EXTS:
        raise OutputError(f"--out must end in .npy, .exr or .png, got {os.path.basename(str(path))!r}")
    return ext


def srgb_encode(linear: np.ndarray) -> np.ndarray:
    c = np.clip(linear, 0.0, 1.0)
    return np.where(c <= 0.0031308, 12.92 * c, 1.055 * np.power(c, 1 / 2.4) - 0.055)


def to_png_rgba8(rgba: np.ndarray) -> np.ndarray:
    """Premultiplied linear RGBA -> straight-alpha sRGB uint8 (PNG stores straight alpha)."""
    a = np.clip(rgba[..., 3:4].astype(np.float64), 0.0, 1.0)
    straight = np.where(a > 0, rgba[..., :3] / np.maximum(a, 1e-12), 0.0)
    out = np.concatenate([srgb_encode(straight), a], axis=-1)
    return np.round(out * 255.0).astype(np.uint8)


def save_image(path, rgba: np.ndarray) -> None:
    """Write the frame to ``path`` by its suffix; the old file stays until the new one is whole."""
    ext = check_out(path)
    rgba = np.ascontiguousarray(rgba, dtype=np.float32)
    if ext == ".exr":
        try:
            import OpenEXR
        except ImportError:
            raise OutputError("writing .exr needs the OpenEXR package (pip install OpenEXR)") from None
    with atomic_write(path) as tmp:
        if ext == ".npy":
            with open(tmp, "wb") as f:    # a file object: np.save adds no second suffix
                np.save(f, rgba)
        elif ext == ".exr":
            header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
            # EXR, like hyvol, stores premultiplied linear colour.
            with OpenEXR.File(header, {"RGBA": rgba}) as f:
                f.write(tmp)
        else:
            import matplotlib
            matplotlib.use("Agg")
            from matplotlib import image as mimage
            mimage.imsave(tmp, to_png_rgba8(rgba), format="png")


def save_npy(path, array: np.ndarray) -> None:
    """An array as .npy at exactly ``path`` (whatever its suffix's case), written atomically."""
    with atomic_write(path) as tmp:
        with open(tmp, "wb") as f:
            np.save(f, array)
