"""Reopen the saved .blend in a fresh process (empty cache: lazy reload) and render again."""
import sys

import bpy
import numpy as np

import _boot

_boot.enable()
hscene = _boot.sub("scene")
cache = _boot.sub("cache")
bpy.ops.wm.open_mainfile(filepath=sys.argv[1])
R = _boot.RESULT
R["cache_entries_after_open"] = len(cache.CACHE)
scene = bpy.context.scene
scene.render.use_border = False
_boot.exr_settings(scene, _boot.WORK / "reopen.exr")
bpy.ops.render.render(write_still=True)
R["cache_entries_after_render"] = len(cache.CACHE)
np.save(_boot.WORK / "reopen_rgba.npy", _boot.rgba_of(_boot.read_exr(_boot.WORK / "reopen.exr")))
R["ramp_elements"] = len(bpy.data.objects["Vol"].hyvol.tf_texture.color_ramp.elements)
