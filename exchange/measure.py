"""One exact measure of a shape, used for ``info``, ``check`` and ``convert`` alike.

The libraries' own ``.volume`` / ``.Volume()`` are not used: build123d counts a sub-assembly
placed several times once, cadquery returns the area of shells and the length of curves
(see the corpus README). Here every figure comes from raw OCCT on unique sub-shapes:

* counts: ``TopExp.MapShapes`` (each placed instance counts separately);
* volume: ``BRepGProp.VolumeProperties_s(shape, props, OnlyClosed=True)`` -- closed solids only;
* area: ``BRepGProp.SurfaceProperties_s``;
* box: ``BRepBndLib.AddOptimal_s(shape, box, useTriangulation=False, useShapeTolerance=False)``;
* validity: ``BRepCheck_Analyzer``;
* surface types: ``BRepAdaptor_Surface(face).GetType()`` per unique face.

Surface type names are spelled in upper snake case (``PLANE``, ``CYLINDER``, ``CONE``,
``SPHERE``, ``TORUS``, ``BEZIER_SURFACE``, ``BSPLINE_SURFACE``, ``SURFACE_OF_REVOLUTION``,
``SURFACE_OF_EXTRUSION``, ``OFFSET_SURFACE``, ``OTHER_SURFACE``), as in the issue's example
``{"PLANE": 6}``; :data:`MANIFEST_NAMES` maps them to the corpus manifest's ``Plane``,
``BSplineSurface``... spelling.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, field

#: OCCT GeomAbs_SurfaceType member name -> JSON spelling
SURFACE_NAMES = {
    "GeomAbs_Plane": "PLANE", "GeomAbs_Cylinder": "CYLINDER", "GeomAbs_Cone": "CONE",
    "GeomAbs_Sphere": "SPHERE", "GeomAbs_Torus": "TORUS", "GeomAbs_BezierSurface": "BEZIER_SURFACE",
    "GeomAbs_BSplineSurface": "BSPLINE_SURFACE", "GeomAbs_SurfaceOfRevolution": "SURFACE_OF_REVOLUTION",
    "GeomAbs_SurfaceOfExtrusion": "SURFACE_OF_EXTRUSION", "GeomAbs_OffsetSurface": "OFFSET_SURFACE",
    "GeomAbs_OtherSurface": "OTHER_SURFACE",
}
#: JSON spelling -> the corpus manifest's spelling
MANIFEST_NAMES = {v: k.removeprefix("GeomAbs_") for k, v in SURFACE_NAMES.items()}

COUNT_FIELDS = ("solids", "shells", "faces", "edges", "vertices")


@dataclass
class Measure:
    """Exact figures of one shape (mm, mm², mm³).

    ``bbox_mm`` is ``[xmin, ymin, zmin, xmax, ymax, zmax]``, or ``None`` for a shape with no
    geometry. ``volume_mm3`` counts closed solids only (0 for open shells and faces).
    """

    solids: int
    shells: int
    faces: int
    edges: int
    vertices: int
    volume_mm3: float
    area_mm2: float
    bbox_mm: list | None
    valid: bool
    surface_types: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        return asdict(self)


def count(shape, kind: str) -> int:
    """Unique sub-shapes of one kind (``"solids"``, ``"faces"``...) via ``TopExp.MapShapes``."""
    from OCP.TopAbs import TopAbs_EDGE, TopAbs_FACE, TopAbs_SHELL, TopAbs_SOLID, TopAbs_VERTEX
    from OCP.TopExp import TopExp
    from OCP.TopTools import TopTools_IndexedMapOfShape

    kinds = {"solids": TopAbs_SOLID, "shells": TopAbs_SHELL, "faces": TopAbs_FACE, "edges": TopAbs_EDGE,
             "vertices": TopAbs_VERTEX}
    m = TopTools_IndexedMapOfShape()
    TopExp.MapShapes_s(shape, kinds[kind], m)
    return m.Extent()


def volume(shape) -> float:
    """Volume of the closed solids in mm³."""
    from OCP.BRepGProp import BRepGProp
    from OCP.GProp import GProp_GProps

    props = GProp_GProps()
    BRepGProp.VolumeProperties_s(shape, props, True)
    return float(props.Mass())


def area(shape) -> float:
    """Total face area in mm²."""
    from OCP.BRepGProp import BRepGProp
    from OCP.GProp import GProp_GProps

    props = GProp_GProps()
    BRepGProp.SurfaceProperties_s(shape, props)
    return float(props.Mass())


def bbox(shape) -> list | None:
    """The optimal axis-aligned box ``[xmin, ymin, zmin, xmax, ymax, zmax]`` in mm."""
    from OCP.Bnd import Bnd_Box
    from OCP.BRepBndLib import BRepBndLib

    box = Bnd_Box()
    BRepBndLib.AddOptimal_s(shape, box, False, False)
    if box.IsVoid():
        return None
    return [float(v) for v in box.Get()]


def surface_types(shape) -> dict:
    """Histogram of surface types over unique faces, most common first."""
    from OCP.BRepAdaptor import BRepAdaptor_Surface
    from OCP.TopAbs import TopAbs_FACE
    from OCP.TopExp import TopExp
    from OCP.TopoDS import TopoDS
    from OCP.TopTools import TopTools_IndexedMapOfShape

    faces = TopTools_IndexedMapOfShape()
    TopExp.MapShapes_s(shape, TopAbs_FACE, faces)
    hist: dict[str, int] = {}
    for i in range(1, faces.Extent() + 1):
        kind = BRepAdaptor_Surface(TopoDS.Face_s(faces.FindKey(i)), False).GetType()
        name = SURFACE_NAMES.get(kind.name, kind.name.removeprefix("GeomAbs_").upper())
        hist[name] = hist.get(name, 0) + 1
    return dict(sorted(hist.items(), key=lambda kv: (-kv[1], kv[0])))


def is_valid(shape) -> bool:
    """``BRepCheck_Analyzer(shape).IsValid()``."""
    from OCP.BRepCheck import BRepCheck_Analyzer

    return bool(BRepCheck_Analyzer(shape).IsValid())


def _leaves(shape):
    """The non-compound pieces of ``shape`` with their composed placement, compounds opened."""
    from OCP.TopAbs import TopAbs_COMPOUND
    from OCP.TopoDS import TopoDS_Iterator

    out, stack = [], [shape]
    while stack:
        s = stack.pop()
        if s.ShapeType() == TopAbs_COMPOUND:
            it = TopoDS_Iterator(s)
            while it.More():
                stack.append(it.Value())
                it.Next()
        else:
            out.append(s)
    return out


def _rotation(loc):
    """``(R (3,3), t (3,), rigid)`` of a location; ``rigid`` is false with scale or mirror."""
    import numpy as np

    trsf = loc.Transformation()
    r = np.array([[trsf.Value(i, j) for j in (1, 2, 3)] for i in (1, 2, 3)])
    t = np.array([trsf.Value(i, 4) for i in (1, 2, 3)])
    rigid = abs(trsf.ScaleFactor() - 1.0) < 1e-12 and not trsf.IsNegative()
    return r, t, rigid


def _is_signed_permutation(r) -> bool:
    import numpy as np

    a = np.abs(r)
    return bool(np.all((a < 1e-15) | (np.abs(a - 1.0) < 1e-15)))


def measure(shape) -> Measure:
    """All figures of ``shape`` with the one exact method described in the module docstring.

    Assemblies place the same part many times. Volume, area and validity do not change under
    a rigid placement, and the box of a part moved by a translation combined with a rotation
    by multiples of 90 degrees is its own box moved the same way, so each distinct part is
    measured once and its figures reused for its instances (exactly the sums OCCT forms over
    the whole compound, up to round-off). Placements with a scale, a mirror or another
    rotation are measured directly.

    Parameters
    ----------
    shape : OCP.TopoDS.TopoDS_Shape

    Returns
    -------
    Measure

    Raises
    ------
    ExchangeError
        When OCCT fails on the shape (broken geometry it cannot integrate or bound).
    """
    from exchange.errors import ExchangeError

    try:
        return _measure(shape)
    except ExchangeError:
        raise
    except Exception as e:  # noqa: BLE001 - OCCT raises Standard_Failure subclasses
        raise ExchangeError(f"OCCT could not measure the shape: {' '.join(str(e).split()) or type(e).__name__}") from e


def _measure(shape) -> Measure:
    """All figures of ``shape`` with the one exact method described in the module docstring.

    Assemblies place the same part many times. Volume, area and validity do not change under
    a rigid placement, and the box of a part moved by a translation combined with a rotation
    by multiples of 90 degrees is its own box moved the same way, so each distinct part is
    measured once and its figures reused for its instances (exactly the sums OCCT forms over
    the whole compound, up to round-off). Placements with a scale, a mirror or another
    rotation are measured directly.

    Parameters
    ----------
    shape : OCP.TopoDS.TopoDS_Shape

    Returns
    -------
    Measure
    """
    import numpy as np
    from OCP.TopLoc import TopLoc_Location
    from OCP.TopTools import TopTools_IndexedMapOfShape

    from exchange._occt import quiet_stdout

    with quiet_stdout():
        counts = {k: count(shape, k) for k in COUNT_FIELDS}
        protos = TopTools_IndexedMapOfShape()
        cache: dict = {}
        vol = ar = 0.0
        valid = True
        lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
        for leaf in _leaves(shape):
            r, t, rigid = _rotation(leaf.Location())
            if rigid:
                proto = leaf.Located(TopLoc_Location())
                key = (protos.Add(proto), int(leaf.Orientation()))
                if key not in cache:
                    cache[key] = (volume(proto), area(proto), is_valid(proto), bbox(proto))
                v, a, ok, box = cache[key]
                if box is not None and not _is_signed_permutation(r):
                    box = bbox(leaf)
                elif box is not None:
                    corners = np.array([box[:3], box[3:]]) @ r.T + t
                    box = list(corners.min(axis=0)) + list(corners.max(axis=0))
            else:
                v, a, ok, box = volume(leaf), area(leaf), is_valid(leaf), bbox(leaf)
            vol += v
            ar += a
            valid = valid and ok
            if box is not None:
                lo = np.minimum(lo, box[:3])
                hi = np.maximum(hi, box[3:])
        box = None if not np.all(np.isfinite(lo)) else [float(x) for x in (*lo, *hi)]
        return Measure(**counts, volume_mm3=float(vol), area_mm2=float(ar), bbox_mm=box, valid=valid,
                       surface_types=surface_types(shape))
