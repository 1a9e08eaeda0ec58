"""A .vdb that Blender imports and Cycles renders sits where the HyVol volume made from it renders.

An imported Volume object rendered by Cycles and its HyVol volume (``api.from_volume_object``)
rendered by the HYVOL engine must show one shape in one place. Both are rendered through the
same orthographic cameras and compared in world units: the centroid of the image's
brightness and the silhouette's edges. Where Cycles itself puts the voxels is checked too,
against the cell each Blender line draws voxel ``i`` as (``blender_cell``).

This file is also the check script Blender runs (``python -S -s test_placement_cycles.py``
under the line's bpy, see conftest.py); the part after ``if __name__ == "__main__"`` is that
side.

Both renderers are made to show the same continuous field, so any difference is placement:

- Emission only in Cycles and a thin medium in hyvol (alpha linear in the value, small), so
  a pixel's brightness is proportional to the value integrated along its ray in both.
- Cycles interpolates trilinearly with zero outside the active voxels; hyvol interpolates
  trilinearly inside the active box and clamps at its faces. A one-voxel apron of active
  zero voxels puts the box's faces where the field is zero anyway, so the two agree there.
- Rays along an axis stepped one voxel apart sum the hat-interpolated field exactly, at
  any offset, so hyvol's fixed step and Cycles' jittered one integrate the same thing.
"""
import pathlib
import time

import numpy as np

HERE = pathlib.Path(__file__).resolve()
RES = 64
#: Blender 5.2's Cycles renders this volume far noisier than 4.5's: at 8 samples the edges
#: measured here wander by up to 0.15 voxel there, at 32 by 0.03 (4.5: 0.03 at either).
SAMPLES = 32
#: Voxels of value 1: a 2x2x2 block at indices 8-9, and three voxels that make it
#: asymmetric along every axis (a flip or a swap of axes moves the centroid).
VOXELS = ([(i, j, k) for i in (8, 9) for j in (8, 9) for k in (8, 9)]
          + [(10, 8, 8), (10, 8, 9), (8, 9, 10)])
#: voxel size and the transform's translation.
CASES = {"unit": (1.0, (0.0, 0.0, 0.0)), "half_moved": (0.5, (0.3, -1.2, 0.7))}
#: Orthographic cameras: one looking down -Z (image right = +X, up = +Y) and one down -X
#: (right = +Y, up = +Z), as Euler rotations of a Blender camera (which looks down its -Z).
VIEWS = {"top": (0.0, 0.0, 0.0), "side": (np.pi / 2, 0.0, np.pi / 2)}
#: Both images' luminance profiles are cut at this fraction of their peak. Every profile
#: of this shape crosses it where it is steep (no plateau sits at half the peak).
EDGE_LEVEL = 0.5
SMOOTH = 5
TOL_VOXELS = 0.1


def blender_cell(version) -> float:
    """Where the cell Cycles renders voxel ``i`` as starts, minus ``i``, in index space.

    Measured with this file: Blender 4.5.15 renders the cell [i, i + 1] and 5.2.3 the cell
    [i - 0.5, i + 0.5] (OpenVDB's own convention, voxel centres on the integers); 5.0 and
    5.1 were not measured. hyvol reads VDBs in OpenVDB's convention (native/hyvol/vdb.py)
    and the add-on moves its objects by half a voxel on Blender 4 (addon/scene.py).
    """
    return 0.0 if tuple(version) < (5, 0) else -0.5


# ----- the measurements (pytest side) ------------------------------------------------------

def _pixel_coords(cam):
    """Camera-plane coordinates (world units) of the pixel centres: columns (u) and rows (v)."""
    ps = cam["ortho_scale"] / RES
    u = (np.arange(RES) + 0.5 - RES / 2) * ps
    v = (RES / 2 - np.arange(RES) - 0.5) * ps     # row 0 is the image's top
    return u, v


def centroid(lum, cam):
    u, v = _pixel_coords(cam)
    m = float(lum.sum())
    return np.array([(lum.sum(axis=0) * u).sum() / m, (lum.sum(axis=1) * v).sum() / m])


def _crossings(profile, x, level):
    """First and last place where ``profile`` (over increasing ``x``) crosses ``level``, interpolated."""
    above = np.flatnonzero(profile >= level)
    i, j = above[0], above[-1]
    assert 0 < i and j < len(profile) - 1, "the silhouette must lie inside the frame"
    lo = x[i - 1] + (level - profile[i - 1]) / (profile[i] - profile[i - 1]) * (x[i] - x[i - 1])
    hi = x[j] + (profile[j] - level) / (profile[j] - profile[j + 1]) * (x[j + 1] - x[j])
    return lo, hi


def edges(lum, cam):
    """The silhouette's left, right, bottom and top edges in the camera plane (world units),
    from the image's column and row sums (which average Cycles' noise)."""
    u, v = _pixel_coords(cam)
    out = []
    for p, x in ((lum.sum(axis=0), u), (lum.sum(axis=1)[::-1], v[::-1])):
        # A 5-pixel box (half a voxel at most) keeps Cycles' noise out of the peak; where
        # the profile is straight it moves no crossing.
        p = np.convolve(p, np.ones(SMOOTH) / SMOOTH, mode="same")
        out += _crossings(p, x, EDGE_LEVEL * p.max())
    return np.array(out)


def expected_centroid(cam, voxel, offset, cell):
    """Where the centres of the voxels' cells (starting at ``i + cell``) average to, in the camera plane."""
    world = np.array([(np.array(ijk) + cell + 0.5) * voxel + offset for ijk in VOXELS]).mean(axis=0)
    m = np.array(cam["matrix_world"])
    local = np.linalg.solve(m[:3, :3], world - m[:3, 3])
    return local[:2]


# ----- the tests ---------------------------------------------------------------------------

def _images(res, case, view):
    work = res["_work"]
    return (np.load(work / f"{case}_{view}_cycles.npy"), np.load(work / f"{case}_{view}_hyvol.npy"),
            res["cameras"][f"{case}_{view}"])


if __name__ != "__main__":
    # Only pytest's side: the Blender side runs where pytest may be missing (the 4.2 line).
    import pytest

    @pytest.fixture(scope="module")
    def placement(blender):
        res = blender.run(HERE, timeout=300)
        if res.get("openvdb_error") is not None:
            # The bpy 4.2 wheel has no OpenVDB module, so it neither writes nor reads .vdb files.
            assert blender.version < (4, 4), res["openvdb_error"]
            pytest.skip(f"Blender {blender.line} reads no .vdb files: {res['openvdb_error']}")
        assert res.get("tf_error") and max(res["tf_error"].values()) < 1e-6, res["_log"]
        return res

    def _measured(placement, case, view, cell):
        """Differences in voxels: hyvol - Cycles centroid and edges, Cycles - the cells' centroid."""
        cyc, hv, cam = _images(placement, case, view)
        voxel, offset = CASES[case]
        assert cyc.max() > 0 and hv.max() > 0, "both renders must show the volume"
        d = {"centroid": (centroid(hv, cam) - centroid(cyc, cam)) / voxel,
             "edges": (edges(hv, cam) - edges(cyc, cam)) / voxel,
             "cycles": (centroid(cyc, cam) - expected_centroid(cam, voxel, offset, cell)) / voxel}
        what = (f"{case}/{view}, in voxels: hyvol - Cycles centroid {np.round(d['centroid'], 3).tolist()}, "
                f"edges (left, right, bottom, top) {np.round(d['edges'], 3).tolist()}; "
                f"Cycles - cells [i{cell:+g}, i{cell + 1:+g}] {np.round(d['cycles'], 3).tolist()}")
        print(what)
        return d, what

    @pytest.mark.parametrize("view", sorted(VIEWS))
    @pytest.mark.parametrize("case", sorted(CASES))
    def test_cycles_renders_voxels_in_the_cells_this_blender_line_uses(blender, placement, case, view):
        # A Blender that moves its voxels again fails here first.
        d, what = _measured(placement, case, view, blender_cell(blender.version))
        assert np.abs(d["cycles"]).max() <= TOL_VOXELS, what

    @pytest.mark.parametrize("view", sorted(VIEWS))
    @pytest.mark.parametrize("case", sorted(CASES))
    def test_hyvol_volume_renders_where_cycles_renders_its_volume_object(blender, placement, case, view):
        d, what = _measured(placement, case, view, blender_cell(blender.version))
        assert np.abs(d["centroid"]).max() <= TOL_VOXELS, what
        assert np.abs(d["edges"]).max() <= TOL_VOXELS, what


# ----- the Blender side --------------------------------------------------------------------

def _write_vdb(openvdb, path, voxel, offset):
    grid = openvdb.FloatGrid()
    grid.name = "density"
    acc = grid.getAccessor()
    lo, hi = np.min(VOXELS, axis=0) - 1, np.max(VOXELS, axis=0) + 1
    for i in range(lo[0], hi[0] + 1):
        for j in range(lo[1], hi[1] + 1):
            for k in range(lo[2], hi[2] + 1):
                acc.setValueOn((int(i), int(j), int(k)), 0.0)    # the apron (see the module docstring)
    for ijk in VOXELS:
        acc.setValueOn(ijk, 1.0)
    xf = openvdb.createLinearTransform(voxelSize=voxel)
    xf.postTranslate(offset)
    grid.transform = xf
    openvdb.write(str(path), grids=[grid])


def _emission_material(bpy):
    mat = bpy.data.materials.new("glow")
    if mat.node_tree is None:     # Blender 5 materials always have nodes
        mat.use_nodes = True
    nt = mat.node_tree
    for n in list(nt.nodes):
        nt.nodes.remove(n)
    out = nt.nodes.new("ShaderNodeOutputMaterial")
    glow = nt.nodes.new("ShaderNodeEmission")
    attr = nt.nodes.new("ShaderNodeAttribute")
    attr.attribute_name = "density"
    nt.links.new(attr.outputs["Fac"], glow.inputs["Strength"])
    nt.links.new(glow.outputs["Emission"], out.inputs["Volume"])
    return mat


def _aim(bpy, cam, rotation, voxel, offset):
    """Point the orthographic camera along ``rotation``'s -Z at the voxels' cells; its pose for the pytest side."""
    lo = (np.min(VOXELS, axis=0) * voxel) + offset
    hi = ((np.max(VOXELS, axis=0) + 1) * voxel) + offset
    cam.rotation_euler = rotation
    bpy.context.view_layer.update()
    back = np.array(cam.matrix_world.to_3x3().col[2])     # the camera sits behind, along its +Z
    cam.location = tuple((lo + hi) / 2 + back * 20 * voxel)
    # The shape spans 3 voxels and its interpolated field half a voxel more on each side;
    # the rest is room for a renderer that puts it half a voxel off.
    cam.data.ortho_scale = 6.0 * voxel
    bpy.context.view_layer.update()
    return {"matrix_world": [list(row) for row in cam.matrix_world], "ortho_scale": cam.data.ortho_scale}


def _render(bpy, scene, path):
    import _boot
    _boot.exr_settings(scene, path)
    t = time.perf_counter()
    bpy.ops.render.render(write_still=True)
    _boot.RESULT.setdefault("render_s", {})[path.stem] = time.perf_counter() - t
    rgba = _boot.rgba_of(_boot.read_exr(path))
    return rgba[..., :3].sum(axis=-1)


def _in_blender():
    import sys
    sys.path.insert(0, str(HERE.parent / "scripts"))
    import bpy
    import _boot
    R, W = _boot.RESULT, _boot.WORK
    R["openvdb_error"] = _boot.openvdb_error()
    if R["openvdb_error"] is not None:
        return
    _boot.enable()
    api = _boot.sub("api")
    import hyvol
    bpy.utils.expose_bundled_modules()
    import openvdb
    # Alpha 0.01 * v, zero at v = 0: 256 entries (as many as the ramp is read back with),
    # the first centred on 0 and the last on 1, so that two ramp knots hold it exactly.
    n = 256
    thin = hyvol.TransferFunction([[1, 1, 1, 0.01 * j / (n - 1)] for j in range(n)],
                                  (-0.5 / (n - 1), 1 + 0.5 / (n - 1)))
    t0 = time.perf_counter()
    # One scene for every case (they lie apart, each out of the others' frames), so that
    # Cycles syncs and builds its volumes once: in Blender 5 that costs seconds a scene.
    scene = _boot.new_scene()
    r = scene.render
    r.resolution_x = r.resolution_y = RES
    r.resolution_percentage = 100
    r.film_transparent = True
    glow = _emission_material(bpy)
    vobjs = {}
    for case, (voxel, offset) in CASES.items():
        path = W / f"{case}.vdb"
        _write_vdb(openvdb, path, voxel, offset)
        bpy.ops.object.volume_import(filepath=str(path), location=(0, 0, 0))
        vobjs[case] = bpy.context.active_object
        vobjs[case].data.materials.append(glow)
    # One camera moved from shot to shot: Cycles keeps its persistent data over a camera
    # move, not over a change of scene camera.
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    scene.collection.objects.link(cam)
    scene.camera = cam
    cam.data.type = "ORTHO"
    cam.data.clip_start, cam.data.clip_end = 1e-3, 1e3
    shots = [(case, v) for case in CASES for v in VIEWS]

    def render_all(renderer):
        for case, v in shots:
            R.setdefault("cameras", {})[f"{case}_{v}"] = _aim(bpy, cam, VIEWS[v], *CASES[case])
            name = f"{case}_{v}_{renderer}"
            np.save(W / f"{name}.npy", _render(bpy, scene, W / f"{name}.exr"))

    r.engine = "CYCLES"
    r.use_persistent_data = True
    cy = scene.cycles
    cy.device, cy.samples = "CPU", SAMPLES
    cy.use_denoising = cy.use_adaptive_sampling = False
    render_all("cycles")
    r.use_persistent_data = False
    for case, vobj in vobjs.items():
        hobj = api.from_volume_object(vobj)
        R.setdefault("tf_error", {})[case] = api.set_tf(hobj, thin)
        R.setdefault("origins", {})[case] = list(hobj.matrix_world.translation)
        vobj.hide_render = True
    r.engine = "HYVOL"
    scene.hyvol.device = "CPU"
    render_all("hyvol")
    R["seconds"] = time.perf_counter() - t0


if __name__ == "__main__":
    _in_blender()
