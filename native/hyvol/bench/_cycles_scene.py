"""Render a hyvol scene with Blender's Cycles (CPU): run as ``python _cycles_scene.py SPEC.json``
in its own process, with the ``bpy`` module importable.

The spec names the voxels (.npy, ``(nz, ny, nx)``), the spacing, the TF as colour-ramp stops,
the camera, the resolution and the sample counts. The voxels become a VDB (OpenVDB bundled
with bpy) loaded into a Volume object; its material drives Principled Volume from the same
TF: the ramp gives colour c and alpha a per voxel step h; the extinction is
sigma = -ln(1 - a) / h and the emission sigma * c, with no scattering, which is the
emission-absorption integral of DESIGN.md §5 in the continuum. The film is transparent, so
the EXR holds premultiplied RGBA like hyvol's output. Each seed's image is written as .npy.
"""
from __future__ import annotations

import json
import math
import os
import sys
import time


def blender_cell_start(version) -> float:
    """Where, in index space, the cell Blender renders voxel ``i`` as starts, minus ``i``.

    Blender 4.5 renders voxel ``i`` as the cell ``[i, i + 1]``, Blender 5.2 as
    ``[i - 0.5, i + 0.5]`` (OpenVDB's convention); tests/addon/test_placement_cycles.py
    measures both. 5.0 and 5.1 were not measured.
    """
    return 0.0 if tuple(version) < (5, 0) else -0.5


def _vdb(spec, path, version):
    import numpy as np
    import openvdb as vdb
    data = np.load(spec["voxels"]).astype(np.float32)
    grid = vdb.FloatGrid()
    grid.copyFromArray(np.ascontiguousarray(data.transpose(2, 1, 0)))   # OpenVDB indexes x first
    grid.name = "density"
    s = float(spec["spacing"][0])
    xf = vdb.createLinearTransform(voxelSize=s)
    # hyvol's voxel (i, j, k) is the cell from (i, j, k) * s to (i + 1, j + 1, k + 1) * s
    # (its value at the centre): shift Blender's cell for the voxel onto it.
    shift = -blender_cell_start(version) * s
    if shift:
        xf.postTranslate((shift, shift, shift))
    grid.transform = xf
    vdb.write(str(path), grids=[grid])


def _material(bpy, spec):
    mat = bpy.data.materials.new("hyvol_tf")
    mat.use_nodes = True
    nt = mat.node_tree
    for n in list(nt.nodes):
        nt.nodes.remove(n)
    out = nt.nodes.new("ShaderNodeOutputMaterial")
    vol = nt.nodes.new("ShaderNodeVolumePrincipled")
    attr = nt.nodes.new("ShaderNodeAttribute")
    attr.attribute_name = "density"
    rng = nt.nodes.new("ShaderNodeMapRange")
    rng.clamp = True
    rng.inputs["From Min"].default_value, rng.inputs["From Max"].default_value = spec["tf_range"]
    ramp = nt.nodes.new("ShaderNodeValToRGB")
    ramp.color_ramp.interpolation = "LINEAR"
    stops = spec["stops"]        # [[u, r, g, b, a], ...], at most 32 (Blender's limit)
    els = ramp.color_ramp.elements
    while len(els) < len(stops):
        els.new(0.5)
    for el, (u, r, g, b, a) in zip(els, stops):
        el.position = u
        el.color = (r, g, b, a)
    # sigma = -ln(1 - a) / h, with a kept below 1 so the logarithm stays finite.
    clampa = nt.nodes.new("ShaderNodeMath")
    clampa.operation, clampa.inputs[1].default_value = "MINIMUM", 0.999999
    one_minus = nt.nodes.new("ShaderNodeMath")
    one_minus.operation, one_minus.inputs[0].default_value = "SUBTRACT", 1.0
    ln = nt.nodes.new("ShaderNodeMath")
    ln.operation, ln.inputs[1].default_value = "LOGARITHM", math.e
    sigma = nt.nodes.new("ShaderNodeMath")
    sigma.operation, sigma.inputs[1].default_value = "MULTIPLY", -1.0 / float(min(spec["spacing"]))
    links = nt.links
    links.new(attr.outputs["Fac"], rng.inputs["Value"])
    links.new(rng.outputs["Result"], ramp.inputs["Fac"])
    links.new(ramp.outputs["Alpha"], clampa.inputs[0])
    links.new(clampa.outputs["Value"], one_minus.inputs[1])
    links.new(one_minus.outputs["Value"], ln.inputs[0])
    links.new(ln.outputs["Value"], sigma.inputs[0])
    links.new(sigma.outputs["Value"], vol.inputs["Density"])
    links.new(sigma.outputs["Value"], vol.inputs["Emission Strength"])
    links.new(ramp.outputs["Color"], vol.inputs["Emission Color"])
    vol.inputs["Color"].default_value = (0, 0, 0, 1)               # no scattering
    vol.inputs["Absorption Color"].default_value = (0, 0, 0, 1)    # absorb all channels alike
    vol.inputs["Density Attribute"].default_value = ""
    links.new(vol.outputs["Volume"], out.inputs["Volume"])
    return mat


def _camera(bpy, spec):
    from mathutils import Matrix, Vector
    c = spec["camera"]
    eye, center, up = Vector(c["eye"]), Vector(c["center"]), Vector(c["up"])
    w = (center - eye).normalized()
    u = w.cross(up).normalized()
    v = u.cross(w)
    cam = bpy.data.cameras.new("hyvol_cam")
    cam.sensor_fit = "VERTICAL"
    cam.angle_y = math.radians(c["fovy_deg"])
    cam.clip_start, cam.clip_end = 1e-3, 1e6
    obj = bpy.data.objects.new("hyvol_cam", cam)
    # Blender cameras look down their local -Z with +Y up.
    obj.matrix_world = Matrix(((u.x, v.x, -w.x, eye.x), (u.y, v.y, -w.y, eye.y),
                               (u.z, v.z, -w.z, eye.z), (0, 0, 0, 1)))
    return obj


def main(spec_path):
    import bpy
    import numpy as np
    bpy.utils.expose_bundled_modules()
    spec = json.loads(open(spec_path).read())
    work = spec["work"]
    t0 = time.perf_counter()
    bpy.ops.wm.read_factory_settings(use_empty=True)
    vdb_path = f"{work}/volume.vdb"
    _vdb(spec, vdb_path, bpy.app.version)
    scene = bpy.context.scene
    vol = bpy.data.volumes.new("hyvol_volume")
    vol.filepath = vdb_path
    obj = bpy.data.objects.new("hyvol_volume", vol)
    scene.collection.objects.link(obj)
    vol.materials.append(_material(bpy, spec))
    vol.render.step_size = 0.0          # auto: one voxel, like hyvol's step 1
    cam = _camera(bpy, spec)
    scene.collection.objects.link(cam)
    scene.camera = cam
    world = bpy.data.worlds.new("black")
    world.use_nodes = False
    world.color = (0, 0, 0)
    scene.world = world
    scene.render.engine = "CYCLES"
    cy = scene.cycles
    cy.device = "CPU"
    cy.use_denoising = False
    cy.use_adaptive_sampling = False
    cy.volume_bounces = 0
    cy.max_bounces = 0
    cy.volume_step_rate = 1.0
    cy.volume_max_steps = 4096
    scene.render.threads_mode = "AUTO"
    scene.render.resolution_x = scene.render.resolution_y = spec["res"]
    scene.render.resolution_percentage = 100
    scene.render.film_transparent = True
    scene.view_settings.view_transform = "Standard"
    scene.render.image_settings.file_format = "OPEN_EXR"
    scene.render.image_settings.color_depth = "32"
    scene.render.image_settings.color_mode = "RGBA"
    setup_ms = (time.perf_counter() - t0) * 1e3
    frames = []
    for seed in spec["seeds"]:
        cy.samples = spec["samples"]
        cy.seed = seed
        scene.render.filepath = f"{work}/cycles_{seed}.exr"
        t = time.perf_counter()
        bpy.ops.render.render(write_still=True)
        ms = (time.perf_counter() - t) * 1e3
        img = bpy.data.images.load(scene.render.filepath)
        px = np.array(img.pixels[:], dtype=np.float32).reshape(img.size[1], img.size[0], 4)[::-1]
        bpy.data.images.remove(img)
        np.save(f"{work}/cycles_{seed}.npy", np.ascontiguousarray(px))
        frames.append({"seed": seed, "ms": ms})
    print(json.dumps({"setup_ms": setup_ms, "frames": frames, "blender": bpy.app.version_string,
                      "threads": scene.render.threads}))


if __name__ == "__main__":
    # This folder holds a module named cycles.py, which would shadow Blender's Cycles add-on.
    here = os.path.dirname(os.path.realpath(__file__))
    sys.path[:] = [p for p in sys.path if os.path.realpath(p or ".") != here]
    main(sys.argv[1])
