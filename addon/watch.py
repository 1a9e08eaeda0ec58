"""The viewport re-renders when a HyVol setting changes: a message-bus subscription per setting.

Property ``update=`` callbacks would do the same, but any Python callback on a property of
a registered PropertyGroup makes Blender 4.2 crash when the process exits, even after the
class is unregistered. A message-bus subscription is cleared at unregister and leaves
nothing behind. Subscriptions end when a file loads, so a load handler renews them.
"""
import bpy
from bpy.app.handlers import persistent

from . import props, scene as hscene

_OWNER = object()
#: The settings that change the picture.
WATCHED = {
    props.HyvolVolumeSettings: ("method", "step", "ert", "filter", "tf_range"),
    props.HyvolSceneSettings: ("device", "viewport_scale"),
}


def tag_changed():
    """Tag every HyVol volume for an update, so the viewport's view_update renders anew."""
    for obj in bpy.data.objects:
        if hscene.is_volume(obj):
            obj.update_tag()
    for scene in bpy.data.scenes:
        scene.update_tag()


def _subscribe():
    for cls, names in WATCHED.items():
        for name in names:
            bpy.msgbus.subscribe_rna(key=(cls, name), owner=_OWNER, args=(), notify=tag_changed)


@persistent
def _renew(*_):
    _subscribe()


def register():
    _subscribe()
    bpy.app.handlers.load_post.append(_renew)


def unregister():
    if _renew in bpy.app.handlers.load_post:
        bpy.app.handlers.load_post.remove(_renew)
    bpy.msgbus.clear_by_owner(_OWNER)
