"""Build a scene from a script and render it headless with the HyVol engine.

A generated n-body volume (no data files needed), a camera looking at it, a transfer
function, then an F12 render written as PNG (and a linear EXR beside it). Runs both ways:

    python examples/nbody_scene.py -- --out nbody.png               # the bpy wheel (pip install bpy)
    blender --background --python examples/nbody_scene.py -- --out nbody.png

Inside Blender the installed HyVol extension is used; with the bpy wheel and no extension
installed, the add-on is registered from this checkout (its engine, ``hyvol``, must be
importable: ``make setup``).
"""
import argparse
import pathlib
import sys

import bpy

ROOT = pathlib.Path(__file__).resolve().parent.parent


def hyvol_addon():
    """The HyVol add-on package: the installed extension if there is one, else this checkout's."""
    import addon_utils
    import importlib
    for mod in addon_utils.modules():
        if mod.__name__.startswith("bl_ext.") and mod.__name__.endswith(".hyvol"):
            addon_utils.enable(mod.__name__, default_set=True)
            return importlib.import_module(mod.__name__)
    sys.path.insert(0, str(ROOT))
    import addon
    addon.register()
    return addon


def parse_args():
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    ap = argparse.ArgumentParser(prog="nbody_scene.py", description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="nbody.png", help="image to write (.png; a .exr is written beside it)")
    ap.add_argument("--size", type=int, default=128, help="voxels per side of the generated volume")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--res", type=int, default=512, help="image width and height in pixels")
    ap.add_argument("--method", default="hybrid-pc")
    ap.add_argument("--device", default="AUTO", choices=["AUTO", "CUDA", "CPU"])
    return ap.parse_args(argv)


def main():
    args = parse_args()
    hv = hyvol_addon()
    print(f"HyVol add-on: {hv.__name__} ({pathlib.Path(hv.__file__).parent})")
    api = hv.api
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene

    # The volume: generated, one object whose world matrix places volume space; scaled to
    # two scene units across.
    vol = api.add_volume(f"gen:nbody:{args.size}:{args.seed}")
    vol.scale = (2.0 / args.size,) * 3
    vol.location = (-1.0, -1.0, -1.0)
    vol.hyvol.method = args.method
    lo, hi = api.data_range(vol)
    api.set_tf_preset(vol, "sparse-simulation", value_range=(lo, 0.6 * hi))

    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    scene.collection.objects.link(cam)
    scene.camera = cam
    cam.data.lens = 40.0
    bpy.context.view_layer.update()
    api.look_at(cam, vol, direction=(1.0, -0.9, 0.55), distance=3.2)

    scene.render.engine = "HYVOL"
    scene.hyvol.device = args.device
    scene.render.resolution_x = scene.render.resolution_y = args.res
    scene.render.resolution_percentage = 100
    scene.render.film_transparent = False
    # HyVol puts the world's Background colour behind the volume (Blender 5 worlds always
    # use nodes; Blender 4 needs them switched on).
    scene.world = bpy.data.worlds.new("World")
    if bpy.app.version < (5, 0):
        scene.world.use_nodes = True
    scene.world.node_tree.nodes["Background"].inputs["Color"].default_value = (0.02, 0.02, 0.03, 1.0)
    # PNGs pass through the view transform: Standard keeps the linear-to-sRGB mapping plain.
    scene.view_settings.view_transform = "Standard"

    out = pathlib.Path(args.out).resolve()
    out.parent.mkdir(parents=True, exist_ok=True)
    for path, fmt, depth in ((out.with_suffix(".exr"), "OPEN_EXR", "32"), (out.with_suffix(".png"), "PNG", "8")):
        scene.render.image_settings.file_format = fmt
        scene.render.image_settings.color_depth = depth
        scene.render.filepath = str(path)
        bpy.ops.render.render(write_still=True)
    print(f"wrote {out.with_suffix('.png')} and {out.with_suffix('.exr')}")


if __name__ == "__main__":
    main()
