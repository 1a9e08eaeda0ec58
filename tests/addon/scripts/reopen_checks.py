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
bpy.utils.expose_bundled_modules()
import OpenImageIO as oiio  # noqa: E402
inp = oiio.ImageInput.open(str(_boot.WORK / "reopen.exr"))
img = inp.read_image(0, 0, 0, 4, "float")
inp.close()
np.save(_boot.WORK / "reopen_rgba.npy", np.asarray(img, np.float32))
R["ramp_elements"] = len(bpy.data.objects["Vol"].hyvol.tf_texture.color_ramp.elements)
