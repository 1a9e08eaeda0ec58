"""Operators (``bpy.ops.hyvol.*``): thin wrappers over ``api``; each module exports CLASSES."""
import bpy

from . import importers, index_ops, tf_ops

CLASSES = (*importers.CLASSES, *index_ops.CLASSES, *tf_ops.CLASSES)


def register():
    for cls in CLASSES:
        bpy.utils.register_class(cls)


def unregister():
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
