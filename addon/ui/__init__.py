"""Panels: the HyVol sidebar tab and the render-properties panels; each module exports CLASSES."""
import bpy

from . import render_panels, sidebar

CLASSES = (*sidebar.CLASSES, *render_panels.CLASSES)


def register():
    for cls in CLASSES:
        bpy.utils.register_class(cls)


def unregister():
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
