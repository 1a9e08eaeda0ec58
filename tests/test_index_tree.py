"""k-d trees: leaves disjoint, inside, tight (or grown to the 8^3 minimum) and covering; the
8^3 and 10 % rules; the flat node array; front-to-back order for random eyes."""
import numpy as np
import pytest

import hyvol
from hyvol import generate
from hyvol import tf as tfmod
from hyvol.tf import from_points
from hyvol.volume import Volume
from test_index_classify import STEP_TF, load
from test_index_oracle import blobs, brute_mask, spike_tf
from test_index_svt import numpy_tight


def volumes(data_dir):
    out = []
    for name in ("bonsai", "aneurism"):
        vol = load(data_dir, name)
        out.append((name, vol, tfmod.default_for(vol)))
    for vol in (generate.nbody(96), generate.holes(64), generate.sphere_shell(40), generate.clusters_many(64)):
        out.append((f"{vol.name}-{vol.dims[0]}", vol, tfmod.default_for(vol)))
    out.append(("blobs", Volume(blobs((70, 45, 37), seed=21)), from_points(STEP_TF, (0, 255))))
    spike = np.full((48, 40, 36), 127, np.uint8)
    spike[3:9, 0:4, 30:36] = 128                      # touches three faces of the volume
    spike[40, 20, 10] = 128
    out.append(("spike", Volume(spike), spike_tf()))
    return out


@pytest.fixture(scope="module")
def cases(data_dir):
    res = []
    for name, vol, tf in volumes(data_dir):
        mask = brute_mask(vol.data, tf)
        for method in ("kd-shallow", "kd-deep"):
            res.append((f"{name}/{method}", vol, tf, mask, hyvol.build(vol, tf, method)))
    return res


def tight_or_grown(mask, box, method):
    """A node is its cells' tight box; a kd-deep node whose tight box held fewer than 8^3 cells
    may instead be that box grown, on its short axes only, to at most 8 cells."""
    tight = numpy_tight(mask, box)
    if tight == list(box):
        return True
    if method != "kd-deep" or np.prod(np.subtract(tight[3:], tight[:3]), dtype=np.int64) >= 8 ** 3:
        return False
    return all(b0 <= t0 and t1 <= b1 and (b0 == t0 and b1 == t1 or b1 - b0 <= 8)
               for b0, b1, t0, t1 in zip(box[:3], box[3:], tight[:3], tight[3:]))


def check_leaves(ix, mask):
    leaves = ix.leaves
    assert leaves.dtype == np.int32 and leaves.ndim == 2 and leaves.shape[1] == 6
    dims = np.array(ix.volume.dims)
    assert np.all(leaves[:, :3] >= 0) and np.all(leaves[:, 3:] <= dims)
    assert np.all(leaves[:, :3] < leaves[:, 3:])
    paint = np.zeros(mask.shape, np.uint8)
    for x0, y0, z0, x1, y1, z1 in leaves:
        paint[z0:z1, y0:y1, x0:x1] += 1
    assert paint.max() <= 1, "leaves overlap"
    assert not np.any(mask & (paint == 0)), "a non-empty voxel cell lies outside every leaf"
    for leaf in leaves:
        assert tight_or_grown(mask, leaf, ix.method), f"leaf {leaf} is not tight"


def check_nodes(ix, mask, rng):
    nodes = ix.nodes
    assert nodes.dtype == np.int32 and nodes.shape[1] == 8
    assert list(nodes[0, :6]) == numpy_tight(mask, [0, 0, 0, *ix.volume.dims])
    parent = np.full(len(nodes), -1)
    depth = np.ones(len(nodes), np.int64)
    for i, (*box, c, axis) in enumerate(nodes):
        if axis == -1:
            continue
        assert 0 <= axis <= 2 and i < c and c + 1 < len(nodes)
        lo, hi = nodes[c, :6], nodes[c + 1, :6]
        for child in (lo, hi):
            assert np.all(child[:3] >= np.array(box[:3])) and np.all(child[3:] <= np.array(box[3:]))
        assert lo[3 + axis] <= hi[axis], "low child not below the high child"
        assert parent[c] == -1 and parent[c + 1] == -1
        parent[c] = parent[c + 1] = i
        depth[c] = depth[c + 1] = depth[i] + 1
    assert np.all(parent[1:] >= 0), "a node that is nobody's child"
    assert ix.stats["height_tree"] == depth.max()
    leaf_rows = np.nonzero(nodes[:, 7] == -1)[0]
    assert sorted(map(tuple, nodes[leaf_rows, :6])) == sorted(map(tuple, ix.leaves))
    inner = np.nonzero(nodes[:, 7] >= 0)[0]
    for i in rng.choice(inner, min(len(inner), 60), replace=False) if len(inner) else []:
        assert tight_or_grown(mask, nodes[i, :6], ix.method), "inner node not tight"


def test_leaves_and_nodes(cases):
    rng = np.random.default_rng(0)
    for name, vol, tf, mask, ix in cases:
        check_leaves(ix, mask)
        check_nodes(ix, mask, rng)
        assert ix.stats["leaves"] == len(ix.leaves) and ix.stats["nodes"] == len(ix.nodes)


def node_volumes(nodes):
    return np.prod((nodes[:, 3:6] - nodes[:, :3]).astype(np.int64), axis=1)


def test_size_rules(cases):
    for name, vol, tf, mask, ix in cases:
        v = node_volumes(ix.nodes)
        if ix.method == "kd-deep":
            assert np.all(v[1:] >= 8 ** 3), name
        else:
            assert np.all(v[1:] >= 0.1 * v[0]), name
            assert len(ix.leaves) <= 10
    deep = {n.split("/")[0]: ix for n, *_, ix in cases if ix.method == "kd-deep"}
    shallow = {n.split("/")[0]: ix for n, *_, ix in cases if ix.method == "kd-shallow"}
    for name in ("bonsai", "aneurism"):
        # the deep tree culls much more and is much deeper than the shallow one
        assert deep[name].stats["leaf_fraction"] < 0.5 * shallow[name].stats["leaf_fraction"]
        assert deep[name].stats["height_tree"] > 2 * shallow[name].stats["height_tree"]


def ray_box(o, d, boxes):
    """Entry and exit t of a ray against boxes (k, 6); t_exit < t_entry means a miss."""
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / d
        t0 = (boxes[:, :3] - o) * inv
        t1 = (boxes[:, 3:] - o) * inv
    tn = np.nanmax(np.minimum(t0, t1), axis=1)
    tf_ = np.nanmin(np.maximum(t0, t1), axis=1)
    return np.maximum(tn, 0.0), tf_


def check_order(ix, rng, eyes, rays_per_eye=60):
    leaves = ix.leaves.astype(np.float64)
    if len(leaves) < 2:
        return 0
    checked = 0
    for eye in eyes:
        order = ix.sorted_leaf_order(eye)
        assert sorted(order.tolist()) == list(range(len(leaves)))
        pos = np.empty(len(order), np.int64)
        pos[order] = np.arange(len(order))
        o = np.asarray(eye) / np.asarray(ix.volume.spacing)
        for _ in range(rays_per_eye):
            a, b = rng.choice(len(leaves), 2, replace=False)
            # a ray from the eye through a random point of leaf a, then on through leaf b's side
            p = leaves[a, :3] + rng.random(3) * (leaves[a, 3:] - leaves[a, :3])
            q = leaves[b, :3] + rng.random(3) * (leaves[b, 3:] - leaves[b, :3])
            for target in (p, q):
                d = target - o
                if np.linalg.norm(d) == 0:
                    continue
                d /= np.linalg.norm(d)
                tn, tx = ray_box(o, d, leaves)
                hit = np.nonzero(tx > tn + 1e-9)[0]
                hit = hit[np.argsort(tn[hit])]
                for i, j in zip(hit[:-1], hit[1:]):
                    if tx[i] <= tn[j] + 1e-9:     # leaf i's segment ends before leaf j's begins
                        assert pos[i] < pos[j], f"leaf {j} sorted before leaf {i} for eye {eye}"
                        checked += 1
    return checked


def test_sorted_leaves_front_to_back(cases):
    rng = np.random.default_rng(5)
    total = 0
    for name, vol, tf, mask, ix in cases:
        ext = np.array(vol.extent)
        eyes = [ext * rng.uniform(-1.5, 2.5, 3) for _ in range(6)] + [ext * rng.uniform(0.1, 0.9, 3)]
        total += check_order(ix, rng, eyes)
        assert np.array_equal(ix.sorted_leaves(eyes[0]), ix.leaves[ix.sorted_leaf_order(eyes[0])])
    assert total > 1000


def test_sorted_leaves_with_anisotropic_spacing():
    data = blobs((40, 50, 60), seed=22)
    vol = Volume(data, spacing=(0.5, 2.0, 1.0))
    ix = hyvol.build(vol, from_points(STEP_TF, (0, 255)), "kd-deep")
    rng = np.random.default_rng(6)
    # eyes in volume space; the test works in voxel units like the index
    eyes = [np.array(vol.extent) * rng.uniform(-1, 2, 3) for _ in range(5)]
    leaves = ix.leaves.astype(np.float64)
    assert len(leaves) > 5
    for eye in eyes:
        o = eye / np.array(vol.spacing)
        order = ix.sorted_leaf_order(eye)
        pos = np.empty(len(order), np.int64)
        pos[order] = np.arange(len(order))
        for _ in range(100):
            a = rng.integers(len(leaves))
            d = leaves[a, :3] + rng.random(3) * (leaves[a, 3:] - leaves[a, :3]) - o
            d /= np.linalg.norm(d)
            tn, tx = ray_box(o, d, leaves)
            hit = np.nonzero(tx > tn + 1e-9)[0]
            hit = hit[np.argsort(tn[hit])]
            for i, j in zip(hit[:-1], hit[1:]):
                if tx[i] <= tn[j] + 1e-9:
                    assert pos[i] < pos[j]


def test_generated_box_is_one_leaf_with_the_trilinear_apron():
    vol = generate.box(64)                       # voxels [16, 48)^3 non-empty
    for method in ("kd-shallow", "kd-deep", "hybrid-pc"):
        ix = hyvol.build(vol, tfmod.default_for(vol), method)
        # samples in the voxel cells next to the box interpolate its voxels: one cell of apron
        assert ix.leaves.tolist() == [[15, 15, 15, 49, 49, 49]]


def test_the_papers_shallow_rule_splits_nodes_down_to_a_tenth_of_the_root_and_stays_exact():
    # The authors' halting rule: a node splits while its volume is >= 10 % of the root's, on its
    # longest axis; hyvol's own rule asks both children to be >= 10 %, so it stops sooner.
    vol = hyvol.load("gen:clusters-many:96:7")
    tf = hyvol.tf.default_for(vol)
    ours = hyvol.build(vol, tf, "kd-shallow")
    paper = hyvol.build(vol, tf, "kd-shallow", kd=hyvol.index.KdOptions(shallow="paper"))
    assert paper.stats["nodes"] > ours.stats["nodes"]
    nodes = np.asarray(paper.nodes)
    vol_of = lambda n: int(np.prod(nodes[n, 3:6].astype(np.int64) - nodes[n, :3]))
    root = vol_of(0)
    inner = np.flatnonzero(nodes[:, 7] >= 0)
    assert all(vol_of(n) >= 0.1 * root for n in inner)
    for n in inner:        # the split is on the node's longest axis
        ext = nodes[n, 3:6] - nodes[n, :3]
        assert ext[nodes[n, 7]] == ext.max()
    cam = hyvol.Camera.orbit(vol, width=48, height=40)
    a, _, ca = hyvol.Renderer(paper, tf, "kd-shallow", backend="cpu").render(cam, counters=True)
    n, _, cn = hyvol.Renderer(vol, tf, "naive", backend="cpu").render(cam, counters=True)
    assert np.abs(a - n).max() <= 1e-5 and np.array_equal(ca["nonempty"], cn["nonempty"])
    with pytest.raises(hyvol.errors.MethodError, match="shallow-tree rule"):
        hyvol.index.KdOptions(shallow="deeper")
