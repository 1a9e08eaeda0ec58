"""Cameras in volume space (DESIGN.md §4) and the rays they shoot.

JSON::

    {"eye": [x, y, z], "center": [x, y, z], "up": [x, y, z], "width": W, "height": H,
     "projection": "perspective", "fovy_deg": F}            # or
     "projection": "orthographic", "ortho_height": h

Optional keys (the Blender add-on needs them):

- ``"shift": [sx, sy]`` — lens shift as in Blender: a fraction of the larger image side
  (in image-plane units) by which the image window moves on the image plane, +x right,
  +y up.
- ``"crop": [x0, y0, x1, y1]`` — render only the pixels ``x0 <= x < x1``,
  ``y0 <= y < y1`` of the W×H image (row 0 on top, half-open); the output is then
  ``(y1 - y0, x1 - x0, 4)``. Each pixel still samples through its centre in the full image.
- ``"mirror": true`` — the image's x axis runs along ``up × forward`` instead of
  ``forward × up``: the camera as seen in a mirrored volume's space (a Blender object
  with a negative scale), where its frame is left-handed.

Pixel ``(x, y)`` is sampled through ``(x + 0.5, y + 0.5)``; row 0 is the top row.
Perspective rays start at the eye; orthographic rays start on the plane through the eye
normal to the view direction. Directions have unit length.
"""
from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field

import numpy as np

from .errors import CameraError

PROJECTIONS = ("perspective", "orthographic")


def _vec(obj, key, n=3):
    val = obj.get(key)
    try:
        arr = np.asarray(val, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        raise CameraError(f"camera {key!r} must be {n} numbers, got {_short(val)}") from None
    if arr.shape != (n,) or not np.all(np.isfinite(arr)):
        raise CameraError(f"camera {key!r} must be {n} finite numbers, got {_short(val)}")
    return arr


def _finite(val) -> bool:
    """A JSON number that is a finite float (not a bool, not an int past float's range)."""
    if isinstance(val, bool) or not isinstance(val, (int, float)):
        return False
    try:
        return math.isfinite(val)
    except OverflowError:
        return False


def _short(val, limit=60) -> str:
    text = repr(val)
    return text if len(text) <= limit else text[:limit] + "..."


def _positive_int(obj, key):
    val = obj.get(key)
    if not _finite(val) or val != int(val) or val <= 0:
        raise CameraError(f"camera {key!r} must be a positive whole number of pixels, got {_short(val)}")
    return int(val)


#: The renderers index pixels in 32 bits.
MAX_PIXELS = 2**31 - 1


@dataclass(eq=False)
class Camera:
    eye: tuple
    center: tuple
    up: tuple
    width: int
    height: int
    projection: str = "perspective"
    fovy_deg: float = 45.0
    ortho_height: float = 1.0
    shift: tuple = (0.0, 0.0)
    crop: tuple | None = None
    mirror: bool = False
    # Derived frame: right, up, forward (unit, float64); filled in __post_init__.
    _u: np.ndarray = field(default=None, repr=False)
    _v: np.ndarray = field(default=None, repr=False)
    _w: np.ndarray = field(default=None, repr=False)

    def __post_init__(self):
        d = {"eye": self.eye, "center": self.center, "up": self.up, "width": self.width,
             "height": self.height, "shift": self.shift}
        eye, center, up = _vec(d, "eye"), _vec(d, "center"), _vec(d, "up")
        self.width, self.height = _positive_int(d, "width"), _positive_int(d, "height")
        if self.width * self.height > MAX_PIXELS:
            raise CameraError(f"camera of {self.width}x{self.height} pixels: more than the {MAX_PIXELS} pixels "
                              "a frame may have")
        shift = _vec(d, "shift", 2)
        if self.projection not in PROJECTIONS:
            raise CameraError(f"camera projection must be 'perspective' or 'orthographic', got {self.projection!r}")
        if self.projection == "perspective":
            f = self.fovy_deg
            if not _finite(f) or not 0 < f < 180:
                raise CameraError(f"camera fovy_deg must be a number in (0, 180), got {_short(f)}")
            self.fovy_deg = float(f)
        else:
            h = self.ortho_height
            if not _finite(h) or not h > 0:
                raise CameraError(f"camera ortho_height must be a positive number, got {_short(h)}")
            self.ortho_height = float(h)
        fwd = center - eye
        dist = np.linalg.norm(fwd)
        scale = max(1.0, float(np.abs(eye).max()), float(np.abs(center).max()))
        if not dist > 1e-9 * scale:
            raise CameraError("camera eye and center coincide: no view direction")
        w = fwd / dist
        if not np.linalg.norm(up) > 0:
            raise CameraError("camera up vector is zero")
        right = np.cross(w, up / np.linalg.norm(up))
        if not np.linalg.norm(right) > 1e-9:
            raise CameraError("camera up vector is parallel to the view direction")
        u = right / np.linalg.norm(right)
        if not isinstance(self.mirror, bool):
            raise CameraError(f"camera mirror must be true or false, got {self.mirror!r}")
        # v is taken before the mirror flips u: up stays up.
        self._u, self._v, self._w = (-u if self.mirror else u), np.cross(u, w), w
        self.eye, self.center, self.up = tuple(eye), tuple(center), tuple(up)
        self.shift = tuple(float(s) for s in shift)
        if self.crop is not None:
            c = self.crop
            if (not isinstance(c, (list, tuple)) or len(c) != 4
                    or not all(isinstance(x, (int, float)) and not isinstance(x, bool) and x == int(x) for x in c)):
                raise CameraError(f"camera crop must be four whole numbers [x0, y0, x1, y1], got {c!r}")
            x0, y0, x1, y1 = (int(x) for x in c)
            if not (0 <= x0 < x1 <= self.width and 0 <= y0 < y1 <= self.height):
                raise CameraError(
                    f"camera crop {list(c)} must satisfy 0 <= x0 < x1 <= {self.width}, 0 <= y0 < y1 <= {self.height}")
            self.crop = (x0, y0, x1, y1)

    # ----- JSON ---------------------------------------------------------------------
    @classmethod
    def from_dict(cls, obj) -> "Camera":
        if not isinstance(obj, dict):
            raise CameraError("camera JSON must be an object")
        missing = [k for k in ("eye", "center", "up", "width", "height") if k not in obj]
        if missing:
            raise CameraError(f"camera JSON lacks {', '.join(repr(k) for k in missing)}")
        proj = obj.get("projection", "perspective")
        key = "fovy_deg" if proj == "perspective" else "ortho_height"
        if proj in PROJECTIONS and key not in obj:
            raise CameraError(f"{proj} camera JSON lacks {key!r}")
        kw = dict(eye=obj["eye"], center=obj["center"], up=obj["up"], width=obj["width"],
                  height=obj["height"], projection=proj, shift=obj.get("shift", (0.0, 0.0)),
                  crop=obj.get("crop"), mirror=obj.get("mirror", False))
        if proj == "perspective":
            kw["fovy_deg"] = obj["fovy_deg"]
        elif proj == "orthographic":
            kw["ortho_height"] = obj["ortho_height"]
        return cls(**kw)

    @classmethod
    def from_json(cls, text: str) -> "Camera":
        from .files import parse_json
        return cls.from_dict(parse_json(text, "camera", CameraError))

    @classmethod
    def load(cls, path: str | os.PathLike) -> "Camera":
        from .files import read_text
        return cls.from_json(read_text(path, "camera", CameraError))

    def to_dict(self) -> dict:
        out = {"eye": list(self.eye), "center": list(self.center), "up": list(self.up),
               "width": self.width, "height": self.height, "projection": self.projection}
        if self.projection == "perspective":
            out["fovy_deg"] = self.fovy_deg
        else:
            out["ortho_height"] = self.ortho_height
        if any(self.shift):
            out["shift"] = list(self.shift)
        if self.crop is not None:
            out["crop"] = list(self.crop)
        if self.mirror:
            out["mirror"] = True
        return out

    def to_json(self) -> str:
        return json.dumps(self.to_dict())

    def save(self, path) -> None:
        from .files import write_json
        write_json(path, self.to_dict())

    # ----- construction helpers ---------------------------------------------------------
    @classmethod
    def look_at(cls, eye, center, up=(0, 0, 1), width=512, height=512, fovy_deg=45.0, **kw) -> "Camera":
        return cls(eye=eye, center=center, up=up, width=width, height=height, fovy_deg=fovy_deg, **kw)

    @classmethod
    def orthographic(cls, eye, center, up=(0, 0, 1), width=512, height=512, ortho_height=1.0, **kw) -> "Camera":
        return cls(eye=eye, center=center, up=up, width=width, height=height,
                   projection="orthographic", ortho_height=ortho_height, **kw)

    @classmethod
    def orbit(cls, volume, azimuth_deg=35.0, elevation_deg=25.0, distance=2.0, width=512, height=512,
              fovy_deg=35.0) -> "Camera":
        """A perspective camera looking at the volume's centre from outside, z up.

        ``distance`` is in units of the volume's bounding-sphere diameter.
        """
        ext = np.asarray(volume.extent, dtype=np.float64)
        c = ext / 2
        r = float(np.linalg.norm(ext)) * distance
        az, el = math.radians(azimuth_deg), math.radians(elevation_deg)
        eye = c + r * np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
        return cls.look_at(eye, c, (0, 0, 1), width, height, fovy_deg)

    # ----- image window and rays -------------------------------------------------------
    @property
    def window(self) -> tuple[int, int, int, int]:
        """The pixel window rendered: ``(x0, y0, x1, y1)``."""
        return self.crop if self.crop is not None else (0, 0, self.width, self.height)

    @property
    def out_shape(self) -> tuple[int, int]:
        x0, y0, x1, y1 = self.window
        return (y1 - y0, x1 - x0)

    @property
    def frame(self):
        """``(u, v, w)``: unit right, up and forward vectors (float64)."""
        return self._u, self._v, self._w

    def plane(self) -> dict:
        """How pixel centres map to the image plane, for the kernels.

        A pixel centre ``(px, py)`` (full-image pixel units) lands on the image plane at
        ``a = (px * sx + ox)`` along ``u`` and ``b = (py * sy + oy)`` along ``v``, where
        the plane is at distance 1 (perspective, ray direction ``w + a u + b v``,
        normalised) or through the eye (orthographic, ray origin ``eye + a u + b v``,
        direction ``w``).
        """
        W, H = self.width, self.height
        if self.projection == "perspective":
            half_h = math.tan(math.radians(self.fovy_deg) / 2)
        else:
            half_h = self.ortho_height / 2
        half_w = half_h * W / H
        side = 2 * max(half_w, half_h)
        sx = 2 * half_w / W
        sy = -2 * half_h / H
        ox = -half_w + self.shift[0] * side
        oy = half_h + self.shift[1] * side
        return {"sx": sx, "sy": sy, "ox": ox, "oy": oy}

    def rays(self, dtype=np.float64):
        """Origins and unit directions of every pixel of the window, each ``(h, w, 3)``."""
        x0, y0, x1, y1 = self.window
        pl = self.plane()
        px = np.arange(x0, x1, dtype=np.float64) + 0.5
        py = np.arange(y0, y1, dtype=np.float64) + 0.5
        a = (px * pl["sx"] + pl["ox"])[None, :, None]
        b = (py * pl["sy"] + pl["oy"])[:, None, None]
        u, v, w = self.frame
        eye = np.asarray(self.eye, dtype=np.float64)
        if self.projection == "perspective":
            d = w + a * u + b * v
            d = d / np.linalg.norm(d, axis=-1, keepdims=True)
            o = np.broadcast_to(eye, d.shape)
        else:
            o = eye + a * u + b * v
            d = np.broadcast_to(w, o.shape)
        return np.ascontiguousarray(o, dtype=dtype), np.ascontiguousarray(d, dtype=dtype)

    def sort_point(self, extent) -> np.ndarray:
        """The point leaves are sorted front to back from.

        Perspective rays all leave the eye. Orthographic rays leave a plane, so they are
        ordered as seen from a point far back along the view direction, which sorts any
        disjoint boxes the same way as every parallel ray meets them.
        """
        eye = np.asarray(self.eye, dtype=np.float64)
        if self.projection == "perspective":
            return eye
        far = 1e3 * (float(np.linalg.norm(extent)) + float(np.linalg.norm(eye)) + 1.0)
        return eye - far * self._w
