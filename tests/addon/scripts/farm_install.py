"""A farm worker's one-time set-up: `blender --command extension install-file -r user_default -e ZIP`.

That command runs Blender's extension CLI handler (the bl_pkg add-on's ``cli_extension``);
the bpy module has no ``--command`` switch, so this calls the same handler with the same
arguments.
"""
import importlib
import sys

import bpy  # noqa: F401  (starts Blender)

import _boot

bl_pkg = importlib.import_module("bl_pkg")
_boot.RESULT["install_rc"] = bl_pkg.cli_extension(["install-file", "-r", "user_default", "-e", sys.argv[1]])
