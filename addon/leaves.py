"""Boxes as one wireframe mesh: the volume's outline and the index's k-d tree leaves.

Each box is 8 vertices and its 12 edges, no faces, written with ``foreach_set`` from
numpy, so tens of thousands of leaves stay one object that builds in milliseconds.
"""
from __future__ import annotations

import numpy as np
import bpy

# Corner c of a box has bit 0/1/2 set where it takes the high x/y/z; an edge joins two
# corners that differ in one bit.
_EDGES = np.array([(c, c | b) for c in range(8) for b in (1, 2, 4) if not c & b], dtype=np.int32)
_BITS = np.array([[(c >> a) & 1 for a in range(3)] for c in range(8)], dtype=bool)


def box_wire(boxes, scale=(1.0, 1.0, 1.0)):
    """Vertices ``(8L, 3)`` float32 and edges ``(12L, 2)`` int32 of boxes ``[x0,y0,z0,x1,y1,z1]``."""
    boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 6) * np.tile(np.asarray(scale, np.float64), 2)
    lo, hi = boxes[:, None, :3], boxes[:, None, 3:]
    verts = np.where(_BITS[None], hi, lo).astype(np.float32)
    edges = _EDGES[None] + 8 * np.arange(len(boxes), dtype=np.int32)[:, None, None]
    return verts.reshape(-1, 3), edges.reshape(-1, 2)


def wire_mesh(name: str, boxes, scale=(1.0, 1.0, 1.0)) -> bpy.types.Mesh:
    verts, edges = box_wire(boxes, scale)
    mesh = bpy.data.meshes.new(name)
    mesh.vertices.add(len(verts))
    mesh.vertices.foreach_set("co", verts.ravel())
    mesh.edges.add(len(edges))
    mesh.edges.foreach_set("vertices", edges.ravel())
    mesh.update()
    return mesh


def show(volume_obj, leaves, spacing) -> bpy.types.Object:
    """The one leaves object of ``volume_obj``, made or refilled with the boxes ``leaves``.

    It is parented to the volume object with an identity parent inverse, so its mesh is
    in volume space; it is never rendered and cannot be selected by accident.
    """
    mesh = wire_mesh(f"{volume_obj.name} leaves", leaves, spacing)
    obj = volume_obj.hyvol.leaves_object
    if obj is not None and obj.name in bpy.data.objects:
        old = obj.data
        obj.data = mesh
        if old is not None and old.users == 0:
            bpy.data.meshes.remove(old)
    else:
        obj = bpy.data.objects.new(f"{volume_obj.name} leaves", mesh)
        for coll in volume_obj.users_collection:
            coll.objects.link(obj)
        obj.parent = volume_obj
        volume_obj.hyvol.leaves_object = obj
    obj.matrix_parent_inverse.identity()
    obj.matrix_basis.identity()
    obj.display_type = "WIRE"
    obj.hide_render = True
    obj.hide_select = True
    return obj
