"""Tessellate OCP shapes into plain triangle arrays for the kernel."""
from __future__ import annotations

import numpy as np

from exchange.errors import ExchangeError


def tessellate(shape, *, linear: float = 0.01, angular: float = 0.1, relative: bool = False):
    """Triangulate every face of ``shape``.

    Parameters
    ----------
    shape : OCP.TopoDS.TopoDS_Shape
    linear : float
        Linear deflection (chord error) in mm (relative to edge size when ``relative``).
    angular : float
        Angular deflection in radians.

    Returns
    -------
    triangles : (M, 3, 3) float64
        Vertices of each triangle in mm, counter-clockwise seen from outside the material.
    face_index : (M,) int32
        Index of the face (in ``TopExp.MapShapes`` order) each triangle belongs to.

    Raises
    ------
    ExchangeError
        When the shape has no face that could be triangulated.
    """
    from OCP.BRep import BRep_Tool
    from OCP.BRepMesh import BRepMesh_IncrementalMesh
    from OCP.TopAbs import TopAbs_FACE, TopAbs_REVERSED
    from OCP.TopExp import TopExp
    from OCP.TopLoc import TopLoc_Location
    from OCP.TopoDS import TopoDS
    from OCP.TopTools import TopTools_IndexedMapOfShape

    faces = TopTools_IndexedMapOfShape()
    TopExp.MapShapes_s(shape, TopAbs_FACE, faces)
    needs_mesh = False
    for i in range(1, faces.Extent() + 1):
        loc = TopLoc_Location()
        if BRep_Tool.Triangulation_s(TopoDS.Face_s(faces.FindKey(i)), loc) is None:
            needs_mesh = True
            break
    if needs_mesh:
        BRepMesh_IncrementalMesh(shape, linear, relative, angular, True)
    tris, owners = [], []
    for i in range(1, faces.Extent() + 1):
        face = TopoDS.Face_s(faces.FindKey(i))
        loc = TopLoc_Location()
        tri = BRep_Tool.Triangulation_s(face, loc)
        if tri is None or tri.NbTriangles() == 0:
            continue
        trsf = loc.Transformation()
        nodes = np.empty((tri.NbNodes(), 3))
        for k in range(1, tri.NbNodes() + 1):
            p = tri.Node(k).Transformed(trsf)
            nodes[k - 1] = (p.X(), p.Y(), p.Z())
        idx = np.empty((tri.NbTriangles(), 3), dtype=np.int64)
        for k in range(1, tri.NbTriangles() + 1):
            a, b, c = tri.Triangle(k).Get()
            idx[k - 1] = (a - 1, b - 1, c - 1)
        if face.Orientation() == TopAbs_REVERSED:
            idx = idx[:, ::-1]
        tris.append(nodes[idx])
        owners.append(np.full(len(idx), i - 1, dtype=np.int32))
    if not tris:
        raise ExchangeError("shape has no face that could be triangulated")
    return np.ascontiguousarray(np.concatenate(tris)), np.concatenate(owners)
