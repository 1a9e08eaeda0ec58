"""Instances and transforms: collection instances and geometry-node instances render at their
instance matrices, a non-uniform scale renders as that scale in the spacing, a mirrored
object as the mirrored volume; a sheared one is refused in one line."""
import bpy
import mathutils
import numpy as np

import _boot

_boot.enable()
api, hscene, hcam = (_boot.sub(n) for n in ("api", "scene", "camera"))
import hyvol  # noqa: E402

R = _boot.RESULT
W = _boot.WORK
N = 40


def shot(name):
    _boot.exr_settings(bpy.context.scene, W / f"{name}.exr")
    err = _boot.error_of(lambda: bpy.ops.render.render(write_still=True))
    return err if err else _boot.rgba_of(_boot.read_exr(W / f"{name}.exr"))


def diff(a, b):
    return float(np.abs(a - b).max())


def add(source, name, **kw):
    obj = api.add_volume(source, name=name, **kw)
    obj.hyvol.tf_range = (0.0, 40.0)
    obj.hyvol.method = "hybrid-pc"
    return obj


scene = _boot.new_scene()
scene.render.engine = "HYVOL"
scene.hyvol.device = "CPU"
scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = 48, 36, 100
scene.render.film_transparent = True
cam = _boot.add_camera(scene, location=(3.5, -4.0, 2.5))
cam.rotation_euler = (mathutils.Vector((0.0, 0.0, 0.0)) - cam.location).to_track_quat("-Z", "Y").to_euler()
turn = mathutils.Euler((0.3, -0.2, 0.7)).to_matrix().to_4x4()

# ----- collection instances: the source collection is excluded, only its instances show ----
src = bpy.data.collections.new("Source")
scene.collection.children.link(src)
vol = add(f"gen:nbody:{N}:7", "Vol")
for c in list(vol.users_collection):
    c.objects.unlink(vol)
src.objects.link(vol)
vol.matrix_world = turn @ mathutils.Matrix.Scale(1.0 / N, 4)
bpy.context.view_layer.layer_collection.children["Source"].exclude = True
inst = bpy.data.objects.new("Instance", None)
inst.instance_type, inst.instance_collection = "COLLECTION", src
inst.location = (0.4, -0.3, 0.2)
scene.collection.objects.link(inst)
bpy.context.view_layer.update()
got = shot("collection_instance")
dg = bpy.context.evaluated_depsgraph_get()
R["collection_instances"] = [np.asarray(m).tolist() for _, m in hscene.render_volumes(dg)]
# The same volume placed at the instance's matrix, as an object of its own.
bpy.context.view_layer.layer_collection.children["Source"].exclude = False
inst.hide_render = True
keep = vol.matrix_world.copy()
vol.matrix_world = inst.matrix_world @ keep
bpy.context.view_layer.update()
want = shot("collection_direct")
R["collection"] = {"alpha": float(want[..., 3].max()), "diff": diff(got, want)}
vol.matrix_world = keep
bpy.data.objects.remove(inst)

# ----- geometry nodes: Instance on Points of the HyVol object -------------------------------
mesh = bpy.data.meshes.new("Points")
mesh.from_pydata([(-0.5, 0.3, 0.0), (0.6, -0.4, 0.3)], [], [])
points = bpy.data.objects.new("Points", mesh)
scene.collection.objects.link(points)
tree = bpy.data.node_groups.new("Scatter", "GeometryNodeTree")
tree.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
tree.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
n_in, n_out = tree.nodes.new("NodeGroupInput"), tree.nodes.new("NodeGroupOutput")
info, on_points = tree.nodes.new("GeometryNodeObjectInfo"), tree.nodes.new("GeometryNodeInstanceOnPoints")
info.inputs["Object"].default_value = vol
info.inputs["As Instance"].default_value = True
info.transform_space = "RELATIVE"      # keep the volume's own placement (scale 1/N)
tree.links.new(n_in.outputs[0], on_points.inputs["Points"])
tree.links.new(info.outputs["Geometry"], on_points.inputs["Instance"])
tree.links.new(on_points.outputs["Instances"], n_out.inputs[0])
points.modifiers.new("Scatter", "NODES").node_group = tree
bpy.context.view_layer.layer_collection.children["Source"].exclude = True
bpy.context.view_layer.update()
got = shot("gn_instances")
dg = bpy.context.evaluated_depsgraph_get()
gn = [m for _, m in hscene.render_volumes(dg)]
R["gn_count"] = len(gn)
R["gn_translations"] = [[float(x) for x in np.asarray(m)[:3, 3]] for m in gn]
R["vol_translation"] = list(vol.matrix_world.translation)
# Reference: one HyVol object of its own per instance matrix.
points.hide_render = True
bpy.context.view_layer.layer_collection.children["Source"].exclude = False
vol.hide_render = True
copies = []
for i, m in enumerate(gn):
    c = vol.copy()          # shares the source, settings and transfer function
    c.hide_render = False
    scene.collection.objects.link(c)
    c.matrix_world = mathutils.Matrix(np.asarray(m).tolist())   # rows (bpy reads a bare array as columns)
    copies.append(c)
bpy.context.view_layer.update()
want = shot("gn_direct")
R["gn"] = {"alpha": float(want[..., 3].max()), "diff": diff(got, want)}
for c in copies:
    bpy.data.objects.remove(c)
vol.hide_render = False

# ----- non-uniform scale = the same scale in the spacing ------------------------------------
stretch = (2.2 / N, 0.7 / N, 1.3 / N)
vol.matrix_world = turn @ mathutils.Matrix.Diagonal((*stretch, 1.0))
bpy.context.view_layer.update()
scaled = shot("stretched")
vol.hide_render = True
spaced = add(f"gen:nbody:{N}:7", "Spaced", spacing=stretch)
spaced.matrix_world = turn
bpy.context.view_layer.update()
want = shot("spaced")
R["stretch"] = {"alpha": float(want[..., 3].max()), "diff": diff(scaled, want) if not isinstance(scaled, str) else scaled}
bpy.data.objects.remove(spaced)

# ----- a mirrored object = the volume flipped along that axis -------------------------------
vol.hide_render = False
s = 1.0 / N
vol.matrix_world = turn @ mathutils.Matrix.Diagonal((-s, s, s, 1.0))
bpy.context.view_layer.update()
mirrored = shot("mirrored")
vol.hide_render = True
np.save(W / "flipped.npy", np.ascontiguousarray(hyvol.load(f"gen:nbody:{N}:7").data[:, :, ::-1]))
flipped = add(str(W / "flipped.npy"), "Flipped")
flipped.matrix_world = turn @ mathutils.Matrix.Translation((-1.0, 0.0, 0.0)) @ mathutils.Matrix.Scale(s, 4)
bpy.context.view_layer.update()
want = shot("flipped")
R["mirror"] = {"alpha": float(want[..., 3].max()), "diff": diff(mirrored, want) if not isinstance(mirrored, str) else mirrored}
bpy.data.objects.remove(flipped)

# ----- a sheared object is refused in one line ----------------------------------------------
vol.hide_render = False
parent = bpy.data.objects.new("Stretcher", None)
scene.collection.objects.link(parent)
parent.scale = (1.0, 3.0, 1.0)
vol.parent = parent
vol.matrix_basis = mathutils.Euler((0.0, 0.0, 0.6)).to_matrix().to_4x4() @ mathutils.Matrix.Scale(s, 4)
bpy.context.view_layer.update()
R["sheared_error"] = shot("sheared")
