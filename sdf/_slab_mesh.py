"""A closed, watertight slab mesh from a height-field grid: the body of a textured plate.

:func:`slab_mesh` joins a top relief, vertical sides and a flat bottom (strips one grid cell
wide, see its docstring) into one ``trimesh.Trimesh``; :mod:`sdf.surfaces` builds the plates
with it.
"""

from __future__ import annotations

import numpy as np
import trimesh

from models.validation import check_array, check_positive

__all__ = ["slab_mesh"]


def _grid_faces(nx: int, ny: int) -> np.ndarray:
    """Two counter-clockwise (seen from +z) triangles per cell of a row-major nx x ny grid."""
    j, i = np.mgrid[0 : ny - 1, 0 : nx - 1]
    a = (j * nx + i).ravel()
    b, c, d = a + 1, a + nx + 1, a + nx
    return np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])


def slab_mesh(x, y, h, thickness: float) -> trimesh.Trimesh:
    """A closed slab: top surface z = h(x, y), vertical sides, flat bottom at z = -thickness.

    The bottom is a ladder of strips across the plate's shorter side (one grid column or row
    wide, each end closed by a fan from its neighbouring ring vertex), so the slab is watertight
    with outward normals and only ~ 2 (nx + ny) triangles more than its top. Every bottom
    triangle stays within a strip one grid cell wide: a fan from the bottom's centre would make
    ~2 (nx + ny) triangles that all reach the centre, whose bounding boxes inflate the mesh's
    bounding-volume hierarchy there, and a pin's contact query near the plate's centre several
    times slower (the contact itself is on the top only and does not change).

    Parameters
    ----------
    x, y, h : array_like, shape (ny, nx)
        Grid coordinates and heights, m.
    thickness : float
        Distance from z = 0 down to the bottom, m (must exceed the deepest groove).

    Returns
    -------
    trimesh.Trimesh
    """
    x = check_array(x, "x", ndim=2)
    y = check_array(y, "y", shape=x.shape)
    h = check_array(h, "h", shape=x.shape)
    thickness = float(check_positive(thickness, "thickness"))
    if -h.min() >= thickness:
        raise ValueError(
            f"thickness ({thickness:g} m) must exceed the relief depth ({-h.min():g} m)"
        )
    ny, nx = x.shape
    top = np.column_stack([x.ravel(), y.ravel(), h.ravel()])
    # boundary ring of the top grid, counter-clockwise seen from +z
    idx = np.arange(nx * ny).reshape(ny, nx)
    ring = np.concatenate(
        [idx[0, :-1], idx[:-1, -1], idx[-1, :0:-1], idx[:0:-1, 0]]
    )  # bottom edge -> right edge -> top edge (reversed) -> left edge (reversed)
    n_top, n_ring = len(top), len(ring)
    bottom = top[ring].copy()
    bottom[:, 2] = -thickness
    vertices = np.concatenate([top, bottom])
    faces = [_grid_faces(nx, ny)]
    k = np.arange(n_ring)
    k1 = (k + 1) % n_ring
    t0, t1 = ring[k], ring[k1]
    b0, b1 = n_top + k, n_top + k1
    faces.append(np.stack([t0, b0, b1], 1))  # sides, outward for a ccw ring
    faces.append(np.stack([t0, b1, t1], 1))
    faces.append(_bottom_faces(nx, ny, n_top, vertices))
    return trimesh.Trimesh(vertices=vertices, faces=np.concatenate(faces), process=False)


def _bottom_faces(nx: int, ny: int, n_top: int, vertices: np.ndarray) -> np.ndarray:
    """Triangles of the slab's flat bottom (facing -z) on its ring vertices (``n_top`` on).

    Strips one cell wide across the shorter side: ``b[i]`` / ``t[i]`` are the vertices of the
    two long edges at column i, ``lo`` / ``hi`` those of the two short edges; the strips join
    ``b[i], b[i+1], t[i+1], t[i]`` for the inner columns and each short edge is closed by a fan
    from the neighbouring column's ``b`` vertex. A grid under 4 columns gets one fan.
    """
    n_ring = 2 * (nx - 1) + 2 * (ny - 1)
    ring = n_top + np.arange(n_ring)
    # the ring runs y = min (x up), x = max (y up), y = max (x down), x = min (y down)
    edges = (ring[:nx],  # y = min, x up
             ring[nx - 1:nx + ny - 1],  # x = max, y up
             ring[nx + ny - 2:2 * nx + ny - 2][::-1],  # y = max, x up
             np.r_[ring[2 * nx + ny - 3:], ring[:1]][::-1])  # x = min, y up
    b, hi, t, lo = edges if nx >= ny else (edges[3], edges[2], edges[1], edges[0])
    n = len(b)
    if n < 4:
        tris = np.stack([np.full(n_ring - 2, ring[0]), ring[1:-1], ring[2:]], 1)
    else:
        tris = [(b[1], lo[j], lo[j + 1]) for j in range(len(lo) - 1)] + [(b[1], t[0], t[1])]
        for i in range(1, n - 2):
            tris += [(b[i], b[i + 1], t[i + 1]), (b[i], t[i + 1], t[i])]
        tris += [(b[n - 2], hi[j], hi[j + 1]) for j in range(len(hi) - 1)]
        tris = np.array(tris + [(b[n - 2], t[n - 1], t[n - 2])])
    p = vertices[tris]
    flip = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])[:, 2] > 0  # face -z
    tris[flip] = tris[flip][:, ::-1]
    return tris
