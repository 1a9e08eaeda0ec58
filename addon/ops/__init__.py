"""Operators (``bpy.ops.hyvol.*``): thin wrappers over ``api``; each module exports CLASSES."""
import bpy

from . import importers, index_ops, tf_ops

CLASSES = (*importers.CLASSES, *index_ops.CLASSES, *tf_ops.CLASSES)


register, unregister = bpy.utils.register_classes_factory(CLASSES)
