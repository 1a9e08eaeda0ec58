"""Install the built zip into the sandboxed user folder, enable it, and toggle it twice."""
import sys

import bpy

import _boot

zip_path = sys.argv[1]
R = _boot.RESULT
R["blender"] = bpy.app.version_string
r = bpy.ops.extensions.package_install_files(filepath=zip_path, repo="user_default", enable_on_install=True)
R["install_op"] = sorted(r)
R["enabled"] = [a.module for a in bpy.context.preferences.addons if a.module == _boot.ADDON]

import hyvol  # noqa: E402  (after the install: the bundled wheel provides it)
import hyvol._core  # noqa: E402
import warp  # noqa: E402
R["hyvol_file"] = hyvol.__file__
R["hyvol_module"] = hyvol._core.__file__
R["warp_file"] = warp.__file__
R["user_dir"] = bpy.utils.user_resource("EXTENSIONS")
R["numpy"] = __import__("numpy").__version__


def engine_selectable():
    render = bpy.context.scene.render
    try:
        render.engine = "HYVOL"
    except TypeError:       # not among the registered engines
        return False
    render.engine = "BLENDER_WORKBENCH"
    return True


def registered():
    return {"operator": hasattr(bpy.types, "HYVOL_OT_import_raw"),
            "engine": engine_selectable(),
            "panel": hasattr(bpy.types, "HYVOL_PT_load"),
            "props": hasattr(bpy.types.Object, "hyvol")}


import addon_utils  # noqa: E402
R["states"] = [registered()]
for _ in range(2):
    addon_utils.disable(_boot.ADDON, default_set=True, handle_error=_boot._raise)
    R["states"].append(registered())
    addon_utils.enable(_boot.ADDON, default_set=True, handle_error=_boot._raise)
    R["states"].append(registered())
# It stays enabled: the process must still exit (a registered engine used to hang it).
R["installed"] = bool(R["enabled"]) and R["install_op"] == ["FINISHED"]
