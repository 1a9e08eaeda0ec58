"""Where users look: File > Import and Add menu entries, Blender's panels that apply to HyVol,
the world panel, a tooltip on every property, and Last Stats after an F12 render."""
import bpy

import _boot

_boot.enable()
engine, menus, sidebar, hscene = (_boot.sub(n) for n in ("engine", "ui.menus", "ui.sidebar", "scene"))
R = _boot.RESULT


class Layout:
    """Stands in for UILayout (there is no UI in background mode): records what is drawn."""
    use_property_split = False
    operator_context = "EXEC_DEFAULT"

    def __init__(self, log):
        self.log = log

    def _sub(self, *a, **k):
        return Layout(self.log)

    column = row = box = _sub

    def operator(self, idname, **k):
        self.log.append(["operator", idname])

    def operator_menu_enum(self, idname, prop, **k):
        self.log.append(["menu_enum", idname, prop])

    def menu(self, idname, **k):
        self.log.append(["menu", idname])

    def prop(self, data, name, **k):
        assert name in data.bl_rna.properties, (type(data).__name__, name)
        self.log.append(["prop", type(data).__name__, name])

    def label(self, **k):
        self.log.append(["label", k.get("text", "")])


class Fake:
    def __init__(self):
        self.log = []
        self.layout = Layout(self.log)


def drawn(fn, *args):
    f = Fake()
    fn(f, bpy.context, *args)
    return f.log


# ----- menus ------------------------------------------------------------------------------
R["menus"] = {}
for menu, entry in menus.ENTRIES:
    R["menus"][menu.__name__] = {"appended": entry in menu._dyn_ui_initialize(), "drawn": drawn(entry)}
R["add_menu"] = drawn(bpy.types.VIEW3D_MT_hyvol_add.draw)

# ----- Blender's panels while HyVol renders ------------------------------------------------
scene = _boot.new_scene()
scene.render.engine = "HYVOL"
R["compat"] = {}
for name in dir(bpy.types):
    cls = getattr(bpy.types, name)
    if isinstance(cls, type) and issubclass(cls, bpy.types.Panel) and hasattr(cls, "COMPAT_ENGINES"):
        R["compat"][name] = "HYVOL" in cls.COMPAT_ENGINES

# ----- the world panel: a Background node's colour, or the world colour --------------------
# (context.world is the Properties editor's: given here with a context override)
world = bpy.data.worlds.new("World")
scene.world = world
with bpy.context.temp_override(world=world):
    if bpy.app.version < (5, 0):
        R["world_plain"] = drawn(bpy.types.HYVOL_PT_world.draw)      # no nodes: the world colour
        world.use_nodes = True
    R["world_poll"] = bpy.types.HYVOL_PT_world.poll(bpy.context)
    R["world_nodes"] = drawn(bpy.types.HYVOL_PT_world.draw)
    tree = world.node_tree
    tree.links.new(tree.nodes.new("ShaderNodeTexSky").outputs[0], engine.background_node(world).inputs["Color"])
    R["world_textured"] = drawn(bpy.types.HYVOL_PT_world.draw)
R["world_textured_color"] = list(engine.world_color(scene)) == list(world.color)

# ----- a tooltip on every property, enum item and operator ----------------------------------
missing = []


def check_struct(where, rna):
    for p in rna.properties:
        if p.identifier == "rna_type" or p.identifier.startswith("bl_") or p.is_hidden:
            continue
        if not p.description.strip():
            missing.append(f"{where}.{p.identifier}")
        if p.type == "ENUM" and not p.is_enum_flag:
            for item in p.enum_items:
                if item.identifier != "NONE" and not item.description.strip():
                    missing.append(f"{where}.{p.identifier}[{item.identifier}]")


props = _boot.sub("props")
check_struct("HyvolVolumeSettings", props.HyvolVolumeSettings.bl_rna)
check_struct("HyvolSceneSettings", props.HyvolSceneSettings.bl_rna)
check_struct("Preferences", bpy.context.preferences.addons[_boot.ADDON].preferences.bl_rna)
for where, prop in (("Object.hyvol", bpy.types.Object.bl_rna.properties["hyvol"]),
                    ("Scene.hyvol", bpy.types.Scene.bl_rna.properties["hyvol"])):
    if not prop.description.strip():
        missing.append(where)
operators = sorted(n for n in dir(bpy.ops.hyvol))
for name in operators:
    rna = getattr(bpy.ops.hyvol, name).get_rna_type()
    if not rna.description.strip():
        missing.append(f"hyvol.{name}")
    check_struct(f"hyvol.{name}", rna)
R["operators"] = operators
R["missing_tooltips"] = missing

# ----- Last Stats after an F12 render that built the index ---------------------------------
bpy.ops.hyvol.add_generated(kind="nbody", size=40, seed=1)
vol = bpy.context.active_object
vol.hyvol.tf_range = (0.0, 40.0)
vol.scale = (1.0 / 40,) * 3
cam = _boot.add_camera(scene, location=(0.5, -3.0, 0.5))
scene.render.resolution_x, scene.render.resolution_y = 24, 24
scene.hyvol.device = "CPU"
_boot.exr_settings(scene, _boot.WORK / "stats.exr")
bpy.ops.render.render(write_still=True)
idx = hscene.cached_index(vol)
R["index_build_ms"] = idx.stats["build_ms"]
R["stored_stats"] = vol.hyvol.stats
R["stats_panel"] = drawn(bpy.types.HYVOL_PT_stats.draw)
R["stats_rows"] = sidebar.stats_rows(sidebar.build_stats(vol), _boot.sub("frame").LAST_STATS[vol.name])
