"""Every operator on the shared data (bonsai raw, smoke.vdb) and on generated volumes, and
their bad-input paths: cancelled with an error report, the scene unchanged."""
import json
import os
import time

import bpy
import mathutils
import numpy as np

import _boot

_boot.enable()
api, hscene, leaves, tframp = (_boot.sub(n) for n in ("api", "scene", "leaves", "tframp"))
import hyvol  # noqa: E402

R = _boot.RESULT
W, DATA = _boot.WORK, _boot.DATA
BONSAI = str(DATA / "bonsai_256x256x256_uint8.raw")
SMOKE = str(DATA / "smoke.vdb")
ops = bpy.ops.hyvol


def failed(name, call):
    """Run an operator that must fail: record its error and whether the scene stayed as it was."""
    before = _boot.snapshot()
    err = _boot.error_of(call)
    R.setdefault("bad", {})[name] = {"error": err, "unchanged": _boot.snapshot() == before}


scene = _boot.new_scene()
R["undo"] = {c: "UNDO" in getattr(bpy.types, c).bl_options for c in (
    "HYVOL_OT_import_raw", "HYVOL_OT_import_vdb", "HYVOL_OT_from_volume_object", "HYVOL_OT_add_generated",
    "HYVOL_OT_build_index", "HYVOL_OT_show_leaves", "HYVOL_OT_tf_preset", "HYVOL_OT_tf_import")}

# ----- import_raw ------------------------------------------------------------------------
ops.import_raw(filepath=BONSAI)
bon = bpy.context.active_object
R["bonsai"] = {"name": bon.name, "dims": list(bon.hyvol.dims), "dtype": bon.hyvol.dtype, "kind": bon.hyvol.kind,
               "edges": len(bon.data.edges), "faces": len(bon.data.polygons), "tf_range": list(bon.hyvol.tf_range),
               "ramp": len(bon.hyvol.tf_texture.color_ramp.elements),
               "box": [list(v.co) for v in bon.data.vertices][7]}
failed("raw_wrong_size", lambda: ops.import_raw(filepath=BONSAI, dims=(256, 256, 255)))
failed("raw_missing", lambda: ops.import_raw(filepath=str(W / "nothing_64x64x64_uint8.raw")))
failed("raw_directory", lambda: ops.import_raw(filepath=str(W)))
plain = W / "plain.raw"
os.symlink(BONSAI, plain)
ops.import_raw(filepath=str(plain), dims=(128, 256, 256), dtype="uint16", spacing=(1.0, 1.0, 2.0))
p = bpy.context.active_object
R["raw_explicit"] = {"dims": list(p.hyvol.dims), "dtype": p.hyvol.dtype, "spacing": list(p.hyvol.spacing),
                     "extent": list(hscene.volume(p).extent)}
bpy.data.objects.remove(p)

# ----- import_vdb, from_volume_object (where this Blender reads .vdb files) ---------------
R["openvdb_error"] = _boot.openvdb_error()
smoke = None
if R["openvdb_error"] is not None:
    failed("vdb_without_openvdb", lambda: ops.import_vdb(filepath=SMOKE))
else:
    ops.import_vdb(filepath=SMOKE, grid="density")
    smoke = bpy.context.active_object
    sv = hscene.volume(smoke)
    R["smoke"] = {"grid": smoke.hyvol.grid, "dims": list(smoke.hyvol.dims), "location": list(smoke.location),
                  "origin": list(sv.origin), "spacing": list(smoke.hyvol.spacing)}
    openvdb = _boot.openvdb_module()
    pts = openvdb.PointDataGrid()          # points, no values on voxels: nothing to render
    pts.name = "points"
    novdb = W / "points.vdb"
    openvdb.write(str(novdb), grids=[pts])
    failed("vdb_no_float_grid", lambda: ops.import_vdb(filepath=str(novdb)))
    failed("vdb_missing", lambda: ops.import_vdb(filepath=str(W / "missing.vdb")))
    garbage = W / "garbage.vdb"
    garbage.write_bytes(b"not a vdb file")
    failed("vdb_unreadable", lambda: ops.import_vdb(filepath=str(garbage)))

    vdata = bpy.data.volumes.new("SmokeData")
    vdata.filepath = SMOKE
    vobj = bpy.data.objects.new("Smoke", vdata)
    scene.collection.objects.link(vobj)
    vobj.location = (1.0, 2.0, 3.0)
    vobj.rotation_euler = (0.0, 0.0, 0.5)
    bpy.context.view_layer.objects.active = vobj
    ops.from_volume_object()
    fv = bpy.context.active_object
    bpy.context.view_layer.update()
    want = vobj.matrix_world @ mathutils.Matrix.Translation(tuple(smoke.location))   # as this Blender places it
    R["from_volume"] = {"parent": fv.parent.name if fv.parent else None, "is_volume": fv.hyvol.is_volume,
                        "shares_datablock": fv.hyvol.source_file == vdata,
                        "matrix_error": max(abs(a - b) for ra, rb in zip(fv.matrix_world, want) for a, b in zip(ra, rb))}
cam = _boot.add_camera(scene)
bpy.context.view_layer.objects.active = cam
failed("from_volume_not_a_volume", lambda: ops.from_volume_object())

# ----- generated ------------------------------------------------------------------------
ops.add_generated(kind="nbody", size=64, seed=3)
gen = bpy.context.active_object
R["generated"] = {"source": gen.hyvol.source, "dims": list(gen.hyvol.dims), "kind": gen.hyvol.kind}

# ----- build_index, show_leaves, export_stats ---------------------------------------------
results = {}
builds = [(bon, "hybrid-pc"), (bon, "kd-deep"), (gen, "kd-shallow")] + ([(smoke, "hybrid-mm")] if smoke else [])
for obj, method in builds:
    bpy.context.view_layer.objects.active = obj
    ops.build_index(method=method)
    stats = json.loads(obj.hyvol.stats)
    ops.show_leaves()
    lo = obj.hyvol.leaves_object
    idx = hscene.cached_index(obj)
    verts = np.empty(len(lo.data.vertices) * 3, np.float32)
    lo.data.vertices.foreach_get("co", verts)
    boxes = verts.reshape(-1, 8, 3)
    sp = np.asarray(hscene.volume(obj).spacing)
    from_mesh = np.concatenate([boxes.min(axis=1), boxes.max(axis=1)], axis=1) / np.tile(sp, 2)
    results[f"{obj.name}/{method}"] = {
        "leaves": stats["leaves"], "index_leaves": len(idx.leaves), "edges": len(lo.data.edges),
        "faces": len(lo.data.polygons), "parent": lo.parent.name, "hide_render": lo.hide_render,
        "leaf_objects": sum(1 for o in bpy.data.objects if o.name.startswith(f"{obj.name} leaves")),
        "boxes_match": bool(np.allclose(from_mesh, idx.leaves, atol=1e-3)),
        "matrix_local_identity": lo.matrix_local == mathutils.Matrix.Identity(4)}
R["index"] = results
bpy.context.view_layer.objects.active = gen
gen.hyvol.method = "kd-deep"
ops.build_index()                       # no method given: the volume keeps its own
R["build_keeps_method"] = [gen.hyvol.method, json.loads(gen.hyvol.stats)["method"]]
R["meshes_after_rebuilds"] = sum(1 for m in bpy.data.meshes if m.name.startswith(f"{bon.name} leaves"))
bpy.context.view_layer.objects.active = bon
ops.export_stats(filepath=str(W / "stats.json"))
R["stats_file"] = json.loads((W / "stats.json").read_text())
failed("stats_unwritable", lambda: ops.export_stats(filepath=str(W / "no" / "such" / "dir" / "s.json")))

# Tens of thousands of leaves stay one object.
rng = np.random.default_rng(0)
lo3 = rng.integers(0, 200, size=(40000, 3))
many = np.concatenate([lo3, lo3 + rng.integers(1, 8, size=(40000, 3))], axis=1).astype(np.int32)
t0 = time.perf_counter()
big = leaves.show(gen, many, (1.0, 1.0, 1.0))
R["many"] = {"edges": len(big.data.edges), "verts": len(big.data.vertices), "seconds": time.perf_counter() - t0,
             "objects": sum(1 for o in bpy.data.objects if o.name.startswith(f"{gen.name} leaves"))}
v, e = leaves.box_wire(many[:1], (1.0, 1.0, 1.0))
R["one_box"] = {"verts": v.tolist(), "edges": e.tolist()}

# ----- transfer function operators ---------------------------------------------------------
bpy.context.view_layer.objects.active = bon
ops.tf_preset(preset="ct-bone")
got = tframp.to_tf(bon)
want_tf = hyvol.tf.preset("ct-bone", value_range=tuple(bon.hyvol.tf_range))
R["preset_error"] = float(np.abs(got.rgba - want_tf.rgba).max())
ops.tf_export(filepath=str(W / "tf.json"))
R["exported_error"] = float(np.abs(hyvol.TransferFunction.load(W / "tf.json").rgba - want_tf.rgba).max())
small = hyvol.TransferFunction(rng.uniform(0, 1, size=(16, 4)), (10.0, 200.0))
small.save(W / "small.json")
ops.tf_import(filepath=str(W / "small.json"))
got = tframp.to_tf(bon)
centres = small.range[0] + (np.arange(256) + 0.5) / 256 * (small.range[1] - small.range[0])
R["import_small"] = {"range": list(bon.hyvol.tf_range), "error": float(np.abs(got.rgba - small.lookup(centres)).max())}
big_tf = hyvol.TransferFunction(rng.uniform(0, 1, size=(300, 4)), (0.0, 255.0))
big_tf.save(W / "big.json")
ops.tf_import(filepath=str(W / "big.json"))
pts, err = tframp.points_from_tf(big_tf)
R["import_big"] = {"elements": len(bon.hyvol.tf_texture.color_ramp.elements), "fit_error": err}
(W / "bad.json").write_text("{ not json")
failed("tf_malformed", lambda: ops.tf_import(filepath=str(W / "bad.json")))

# Operators that need a volume say so when none is active.
bpy.context.view_layer.objects.active = cam
R["poll_without_volume"] = _boot.error_of(lambda: ops.build_index())


# ----- panels: draw() runs against a recording layout (no UI in background mode) ----------
class Layout:
    """Stands in for UILayout: checks every property and operator a panel names."""
    use_property_split = False

    def __init__(self, log):
        self.log = log

    def _sub(self, *a, **k):
        return Layout(self.log)

    column = row = box = _sub

    def prop(self, data, name, **k):
        assert name in data.bl_rna.properties, f"{type(data).__name__} has no property {name!r}"
        self.log.append(("prop", name))

    def operator(self, idname, **k):
        mod, op = idname.split(".")
        assert hasattr(getattr(bpy.ops, mod), op) and getattr(getattr(bpy.ops, mod), op).get_rna_type(), idname
        self.log.append(("operator", idname))

    def operator_menu_enum(self, idname, prop, **k):
        mod, op = idname.split(".")
        assert prop in getattr(getattr(bpy.ops, mod), op).get_rna_type().properties, (idname, prop)
        self.log.append(("menu", idname))

    def template_color_ramp(self, data, name, **k):
        assert getattr(data, name) is not None
        self.log.append(("ramp", name))

    def label(self, **k):
        self.log.append(("label", k.get("text", "")))


class FakePanel:
    def __init__(self):
        self.log = []
        self.layout = Layout(self.log)


drawn = {}
bpy.context.view_layer.objects.active = bon
for cls in (bpy.types.HYVOL_PT_load, bpy.types.HYVOL_PT_tf, bpy.types.HYVOL_PT_method,
            bpy.types.HYVOL_PT_stats, bpy.types.HYVOL_PT_render):
    fake = FakePanel()
    cls.draw(fake, bpy.context)
    drawn[cls.__name__] = fake.log
scene.render.engine = "HYVOL"
drawn["render_poll"] = bpy.types.HYVOL_PT_render.poll(bpy.context)
real_prefs = bpy.context.preferences.addons[_boot.ADDON].preferences
fake = FakePanel()
fake.bl_rna = real_prefs.bl_rna
type(real_prefs).draw(fake, bpy.context)
drawn["preferences"] = fake.log
R["panels"] = {k: (v if isinstance(v, bool) else [list(x) for x in v]) for k, v in drawn.items()}
