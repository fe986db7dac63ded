"""One exact measure of a shape, used for ``info``, ``check`` and ``convert`` alike.

The libraries' own ``.volume`` / ``.Volume()`` are not used: build123d counts a sub-assembly
placed several times once, cadquery returns the area of shells and the length of curves
(see the corpus README). Here every figure comes from raw OCCT on unique sub-shapes:

* counts: ``TopExp.MapShapes`` (each placed instance counts separately);
* volume: ``BRepGProp.VolumeProperties_s(shape, props, OnlyClosed=True)`` -- closed solids only;
* area: ``BRepGProp.SurfaceProperties_s``;
* box: ``BRepBndLib.AddOptimal_s(shape, box, useTriangulation=False, useShapeTolerance=False)``
  (the same union, formed without faces that cannot change it: :func:`optimal_box`);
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


#: surface types whose plain ``BRepBndLib.Add`` box provably contains the face (B-spline and
#: Bezier: convex hull of the poles of the face's spans; sphere, torus: analytic bounds), and
#: whose ``AddOptimal`` runs a costly global search (~0.1 s a face)
_BOUNDED_TYPES = ("GeomAbs_BSplineSurface", "GeomAbs_BezierSurface", "GeomAbs_Sphere", "GeomAbs_Torus")


def optimal_box(shape) -> list | None:
    """The box :func:`bbox` returns, computed face by face, skipping faces that cannot matter.

    ``BRepBndLib.AddOptimal`` forms the union of the optimal boxes of every face occurrence,
    every edge not in a face and every vertex not in an edge (with no shape tolerance, no gap
    is added). The same union is built here, but a B-spline, sphere or torus face whose cheap
    conservative box (``BRepBndLib.Add``) already lies inside the union of the other pieces
    cannot change it, so its expensive optimal box is not computed. Faces are therefore taken
    cheapest first. The result is the same box, not an approximation.
    """
    from OCP import GeomAbs
    from OCP.Bnd import Bnd_Box
    from OCP.BRepAdaptor import BRepAdaptor_Surface
    from OCP.BRepBndLib import BRepBndLib
    from OCP.TopAbs import TopAbs_EDGE, TopAbs_FACE, TopAbs_VERTEX
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS

    bounded = {getattr(GeomAbs, n) for n in _BOUNDED_TYPES}
    first, later = [], []
    for kind, avoid in ((TopAbs_FACE, None), (TopAbs_EDGE, TopAbs_FACE), (TopAbs_VERTEX, TopAbs_EDGE)):
        ex = TopExp_Explorer(shape, kind) if avoid is None else TopExp_Explorer(shape, kind, avoid)
        while ex.More():
            s = ex.Current()
            if kind == TopAbs_FACE and BRepAdaptor_Surface(TopoDS.Face_s(s), False).GetType() in bounded:
                later.append(s)
            else:
                first.append(s)
            ex.Next()
    lo = [float("inf")] * 3
    hi = [float("-inf")] * 3

    def add(s):
        b = Bnd_Box()
        BRepBndLib.AddOptimal_s(s, b, False, False)
        if b.IsVoid():
            return
        v = b.Get()
        for i in range(3):
            lo[i] = min(lo[i], v[i])
            hi[i] = max(hi[i], v[i + 3])

    for s in first:
        add(s)
    pending = []
    for s in later:
        c = Bnd_Box()
        BRepBndLib.Add_s(s, c, False)
        pending.append((s, None if c.IsVoid() else c.Get()))

    def overhang(v):
        if v is None:
            return float("inf")
        return max(max(lo[i] - v[i], v[i + 3] - hi[i]) for i in range(3))

    # The face reaching farthest out first: its exact box tends to cover the others.
    while pending:
        k, far = max(enumerate(overhang(v) for _, v in pending), key=lambda kv: kv[1])
        if far <= 0.0:
            break
        add(pending.pop(k)[0])
    if not all(x <= y for x, y in zip(lo, hi)):
        return None
    return [float(x) for x in (*lo, *hi)]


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


def measure(shape) -> Measure:
    """All figures of ``shape`` with the one exact method described in the module docstring.

    Assemblies place the same part many times. Volume, area and validity do not change under
    a rigid placement, so each distinct part is measured once and its figures reused for its
    instances (exactly the sums OCCT forms over the whole compound, up to round-off);
    placements with a scale or a mirror are measured directly. The box is OCCT's optimal box
    of the whole shape, formed without the faces that cannot change it (:func:`optimal_box`).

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
    """:func:`measure` without the translation of OCCT failures."""
    from OCP.TopLoc import TopLoc_Location
    from OCP.TopTools import TopTools_IndexedMapOfShape

    from exchange._occt import quiet_stdout

    with quiet_stdout():
        counts = {k: count(shape, k) for k in COUNT_FIELDS}
        protos = TopTools_IndexedMapOfShape()
        cache: dict = {}
        vol = ar = 0.0
        valid = True
        for leaf in _leaves(shape):
            _, _, rigid = _rotation(leaf.Location())
            if rigid:
                proto = leaf.Located(TopLoc_Location())
                key = (protos.Add(proto), int(leaf.Orientation()))
                if key not in cache:
                    cache[key] = (volume(proto), area(proto), is_valid(proto))
                v, a, ok = cache[key]
            else:
                v, a, ok = volume(leaf), area(leaf), is_valid(leaf)
            vol += v
            ar += a
            valid = valid and ok
        box = optimal_box(shape)
        return Measure(**counts, volume_mm3=float(vol), area_mm2=float(ar), bbox_mm=box, valid=valid,
                       surface_types=surface_types(shape))
