"""The transfer function as a Blender color ramp with alpha, and back.

The ramp lives in a Blend texture (``Texture.color_ramp``): it is saved with the .blend,
shows the color-ramp widget users know from shader nodes, and carries alpha. A ramp with
linear interpolation whose elements sit at TF entry centres reproduces the TF exactly:
both interpolate linearly between those points and clamp beyond the outermost ones.
Blender allows at most 32 ramp elements, so a TF with more entries is fitted with 32
knots and the largest deviation is reported.
"""
from __future__ import annotations

import numpy as np
import bpy
import hyvol

MAX_ELEMENTS = 32      # Blender's limit for a ColorRamp
ENTRIES = 256          # TF entries sampled from a ramp


def ensure(obj) -> bpy.types.Texture:
    """The object's TF texture, made (with a fake user so it survives save) when missing."""
    tex = obj.hyvol.tf_texture
    if tex is None:
        tex = bpy.data.textures.new(f"HyVol TF {obj.name}", type="BLEND")
        tex.use_color_ramp = True
        tex.use_fake_user = True
        obj.hyvol.tf_texture = tex
    elif not tex.use_color_ramp:
        tex.use_color_ramp = True
    return tex


def to_tf(obj, n: int = ENTRIES) -> hyvol.TransferFunction:
    """The object's TF: its ramp sampled at ``n`` entry centres over its value range."""
    tex = obj.hyvol.tf_texture
    if tex is None or not tex.use_color_ramp:
        raise hyvol.errors.TransferFunctionError(f"{obj.name} has no HyVol transfer function ramp")
    ramp = tex.color_ramp
    # The viewport reads the TF on every view change: sampling the ramp is most of that, so
    # a ramp seen before (its elements and modes) gives its TF back at once.
    key = (tex.name, n, tuple(obj.hyvol.tf_range), ramp.interpolation, ramp.color_mode, ramp.hue_interpolation,
           tuple((e.position, *e.color) for e in ramp.elements))
    tf = _SAMPLED.get(key)
    if tf is None:
        u = (np.arange(n) + 0.5) / n
        rgba = np.array([ramp.evaluate(float(x)) for x in u], dtype=np.float64)
        tf = hyvol.TransferFunction(np.clip(rgba, 0.0, 1.0), key[2], name=tex.name)
        if len(_SAMPLED) >= 64:
            _SAMPLED.pop(next(iter(_SAMPLED)))
        _SAMPLED[key] = tf
    return tf


_SAMPLED: dict = {}     # ramp state -> its TF (TransferFunction is never changed in place)


def set_points(ramp, points) -> None:
    """Replace the ramp's elements by control points ``(u, r, g, b, a)``."""
    points = sorted(points, key=lambda p: p[0])
    if not 1 <= len(points) <= MAX_ELEMENTS:
        raise hyvol.errors.TransferFunctionError(
            f"a color ramp holds 1 to {MAX_ELEMENTS} points, got {len(points)}")
    ramp.interpolation = "LINEAR"
    ramp.color_mode = "RGB"
    els = ramp.elements
    while len(els) > 1:
        els.remove(els[-1])
    els[0].position = float(points[0][0])
    els[0].color = tuple(float(c) for c in points[0][1:5])
    for p in points[1:]:
        el = els.new(float(p[0]))
        el.color = tuple(float(c) for c in p[1:5])


def points_from_tf(tf: hyvol.TransferFunction, max_points: int = MAX_ELEMENTS):
    """Control points ``(u, r, g, b, a)`` at entry centres reproducing ``tf``, and the largest error.

    Knots start at the first and last entry; the entry the current piecewise-linear
    fit misses most is added until the fit is exact or ``max_points`` are used.
    """
    t = tf.rgba.astype(np.float64)
    n = tf.n
    u = (np.arange(n) + 0.5) / n
    knots = [0, n - 1]
    while True:
        ks = sorted(knots)
        fit = np.stack([np.interp(u, u[ks], t[ks, c]) for c in range(4)], axis=1)
        err = np.abs(fit - t).max(axis=1)
        worst = int(np.argmax(err))
        if err[worst] <= 1e-7 or len(knots) >= max_points:
            break
        knots.append(worst)
    ks = sorted(knots)
    return [(float(u[i]), *map(float, t[i])) for i in ks], float(err.max())


def set_tf(obj, tf: hyvol.TransferFunction, points=None) -> float:
    """Show ``tf`` in the object's ramp and range; returns the ramp's largest deviation from it."""
    tex = ensure(obj)
    if points is None:
        points, err = points_from_tf(tf)
    else:
        err = 0.0
    set_points(tex.color_ramp, points)
    obj.hyvol.tf_range = tf.range
    tex.update_tag()
    return err


def set_preset(obj, name: str, value_range=None) -> None:
    """Load a preset of ``hyvol.tf`` by its control points (exact, at most a handful)."""
    if name not in hyvol.tf.PRESETS:
        raise hyvol.errors.TransferFunctionError(
            f"unknown TF preset {name!r} (choose from {', '.join(hyvol.tf.PRESETS)})")
    rng = tuple(value_range) if value_range is not None else tuple(obj.hyvol.tf_range)
    tf = hyvol.tf.preset(name, value_range=rng)
    set_tf(obj, tf, points=hyvol.tf.PRESETS[name])
