"""Panels and menus: the HyVol sidebar tab, the render and world properties, File > Import and
Add menu entries; each module exports CLASSES."""
import bpy

from . import menus, render_panels, sidebar

CLASSES = (*sidebar.CLASSES, *render_panels.CLASSES, *menus.CLASSES)
_classes_register, _classes_unregister = bpy.utils.register_classes_factory(CLASSES)


def register():
    _classes_register()
    menus.register()


def unregister():
    menus.unregister()
    _classes_unregister()
