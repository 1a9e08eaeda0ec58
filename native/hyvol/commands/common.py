"""Arguments that several subcommands share: how to name a volume and a TF."""
from __future__ import annotations

import contextlib

from .. import progress
from ..progress import bar
from ..errors import VolumeError


@contextlib.contextmanager
def progress_bar(desc: str):
    """A bar that follows the hyvol work inside (reading, index, bands) from 0 to 100 %."""
    b = bar(total=1000, desc=desc, bar_format="{desc} {percentage:3.0f}%|{bar}| {elapsed}<{remaining}")
    if b is None:
        yield
        return
    try:
        with progress.watch(progress=lambda f: b.update(int(1000 * f) - b.n),
                            stage=lambda s: b.set_description_str(f"{desc}: {s}")):
            yield
    finally:
        b.close()


def add_volume_args(p):
    p.add_argument("volume", metavar="VOLUME",
                   help="a .raw, .npy, .vdb or .nvdb file, gen:KIND[:N] for a generated volume (e.g. gen:nbody:256), "
                        "or a numbered sequence of files (smoke_####.vdb)")
    p.add_argument("--dims", help="raw dims nx,ny,nz (default: from the file name)")
    p.add_argument("--dtype", help="raw voxel type: uint8, uint16, int16, float32, float64")
    p.add_argument("--spacing", help="voxel spacing sx,sy,sz (default 1,1,1 or the VDB's)")
    p.add_argument("--grid", help="VDB or NanoVDB grid name (default: the first float grid, else the first "
                                  "that converts: integers to float, vectors to their length)")
    p.add_argument("--storage", choices=("auto", "dense", "sparse"), default="auto",
                   help="hold the voxels as one array or as their non-background 8^3 bricks (auto: dense "
                        "unless a VDB's dense box is past the memory budget)")
    p.add_argument("--max-memory", metavar="SIZE",
                   help="refuse a volume or frame that needs more host memory than this, e.g. 16G "
                        "(default: half the memory available; hyvol.limits)")


def add_tf_arg(p, required=False):
    p.add_argument("--tf", metavar="TF.json", required=required,
                   help="transfer function JSON, or preset:NAME (default: the preset that suits the volume)")


def _triple(text, what, cast):
    try:
        vals = tuple(cast(x) for x in text.replace("x", ",").split(","))
    except ValueError:
        raise VolumeError(f"{what} must be three numbers like 1,1,1, got {text!r}") from None
    if len(vals) != 3:
        raise VolumeError(f"{what} must be three numbers like 1,1,1, got {text!r}")
    return vals


def load_settings(args) -> dict:
    """The reading options of ``hyvol.load`` that the arguments give."""
    dims = _triple(args.dims, "--dims", int) if getattr(args, "dims", None) else None
    spacing = _triple(args.spacing, "--spacing", float) if getattr(args, "spacing", None) else None
    return dict(dims=dims, dtype=getattr(args, "dtype", None), spacing=spacing, grid=getattr(args, "grid", None),
                storage=getattr(args, "storage", None) or "auto")


def load_volume(args):
    from .. import io
    return io.load(args.volume, **load_settings(args))


def load_tf(args, volume):
    from .. import tf as tfmod
    spec = getattr(args, "tf", None)
    if not spec:
        return tfmod.default_for(volume)
    if spec.startswith("preset:"):
        return tfmod.preset(spec.split(":", 1)[1], volume)
    return tfmod.TransferFunction.load(spec)
