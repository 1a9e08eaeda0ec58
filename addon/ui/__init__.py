"""Panels: the HyVol sidebar tab and the render-properties panels; each module exports CLASSES."""
import bpy

from . import render_panels, sidebar

CLASSES = (*sidebar.CLASSES, *render_panels.CLASSES)


register, unregister = bpy.utils.register_classes_factory(CLASSES)
