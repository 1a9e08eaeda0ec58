"""A farm worker: `blender -b PROJECT/shot.blend -s 2 -e 3 -a` with the extension installed
by the command line, no GPU and no writable HOME.

`blender -b` starts with the user's preferences (which enable the installed extension);
the bpy module starts with factory settings, so the worker reads them first. The bpy 4.2
module crashes reading preferences in background (it reloads icon textures without a GPU
context), so there the installed extension is enabled by name.
"""
import sys

import bpy

import _boot

R = _boot.RESULT
if bpy.app.version >= (4, 3):
    bpy.ops.wm.read_userpref()
    R["enabled"] = _boot.ADDON in {a.module for a in bpy.context.preferences.addons}
else:
    R["enabled"] = None
    _boot.enable()
bpy.ops.wm.open_mainfile(filepath=sys.argv[1])
scene = bpy.context.scene
scene.frame_start, scene.frame_end = 2, 3             # -s 2 -e 3
bpy.ops.render.render(animation=True)                 # -a
from hyvol.rendering import warp_backend  # noqa: E402  (the extension's engine, now imported)
R["kernel_origin"] = warp_backend.kernel_origin
R["kernel_cache"] = warp_backend.warp().config.kernel_cache_dir
R["user_extensions"] = bpy.utils.user_resource("EXTENSIONS")
