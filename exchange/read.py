"""Read CAD files into OCP shapes, with every reader status checked.

``read_shape`` is the single entry point used by every command: STEP (units read from the
file, geometry converted to mm), IGES (OCP's IGES reader: build123d and cadquery have
none), BREP and STL (a mesh only). A file that yields no shape, or only curves/points when a
solid or shell was expected, raises :class:`~exchange.errors.ReadFailed`.
"""
from __future__ import annotations

import logging
import os
from dataclasses import dataclass, field
from pathlib import Path

from exchange.errors import ReadFailed, UnsupportedFormat

log = logging.getLogger(__name__)

FORMATS = {".step": "STEP", ".stp": "STEP", ".iges": "IGES", ".igs": "IGES", ".brep": "BREP",
           ".brp": "BREP", ".stl": "STL"}


@dataclass
class Part:
    """An imported CAD file: the OCP shape plus what the file said about itself.

    Attributes
    ----------
    shape : OCP.TopoDS.TopoDS_Shape
        The whole file's geometry in mm (a compound for assemblies).
    path : str
    format : str
        ``STEP``, ``IGES``, ``BREP`` or ``STL``.
    units_in_file : str
        The length unit the file declares (``MM``, ``INCH``, ``M``...), or ``""``.
    solids : list of (str, TopoDS_Shape)
        Named solids (assembly instances get their product names where the file has them).
    """

    shape: object
    path: str
    format: str
    units_in_file: str = ""
    solids: list = field(default_factory=list)


def format_of(path: str | os.PathLike) -> str:
    """The format name for a path's extension; raises UnsupportedFormat for others."""
    ext = Path(path).suffix.lower()
    if ext not in FORMATS:
        known = ", ".join(sorted(FORMATS))
        raise UnsupportedFormat(f"unknown extension {ext or '(none)'!r}; chipload reads {known}",
                                path=str(path))
    return FORMATS[ext]


def _check_file(path: str) -> None:
    p = Path(path)
    if not p.exists():
        raise ReadFailed("no such file", path=path)
    if p.is_dir():
        raise ReadFailed("is a directory, not a CAD file", path=path)
    if p.stat().st_size == 0:
        raise ReadFailed("file is empty", path=path)
    if not os.access(p, os.R_OK):
        raise ReadFailed("file is not readable (permission denied)", path=path)


def _count(shape, kind) -> int:
    from OCP.TopExp import TopExp
    from OCP.TopTools import TopTools_IndexedMapOfShape

    m = TopTools_IndexedMapOfShape()
    TopExp.MapShapes_s(shape, kind, m)
    return m.Extent()


def _require_surfaces(shape, path: str, *, fmt: str) -> None:
    from OCP.TopAbs import TopAbs_EDGE, TopAbs_FACE, TopAbs_VERTEX

    if shape is None or shape.IsNull():
        raise ReadFailed(f"the {fmt} file yields no shape", path=path)
    if _count(shape, TopAbs_FACE) == 0:
        if _count(shape, TopAbs_EDGE) or _count(shape, TopAbs_VERTEX):
            raise ReadFailed(f"the {fmt} file holds only curves/points, no surfaces or solids", path=path)
        raise ReadFailed(f"the {fmt} file yields no shape", path=path)


def _step_units(reader) -> str:
    from OCP.TColStd import TColStd_SequenceOfAsciiString

    lengths, angles, solid = (TColStd_SequenceOfAsciiString() for _ in range(3))
    try:
        reader.FileUnits(lengths, angles, solid)
    except Exception:  # noqa: BLE001 - old files without a unit context
        return ""
    names = [lengths.Value(i + 1).ToCString() for i in range(lengths.Length())]
    return ",".join(dict.fromkeys(n.upper() for n in names))


def read_step_shape(path: str):
    """Read a STEP file with OCP's reader; returns ``(shape, units_in_file)``."""
    from OCP.IFSelect import IFSelect_RetDone
    from OCP.Interface import Interface_Static
    from OCP.STEPControl import STEPControl_Reader

    # cadquery's importStep(unit=...) leaves a process-wide unit behind; chipload always
    # wants millimetres, so set it explicitly before every read.
    Interface_Static.SetCVal_s("xstep.cascade.unit", "MM")
    reader = STEPControl_Reader()
    status = reader.ReadFile(str(path))
    if status != IFSelect_RetDone:
        raise ReadFailed(f"not a readable STEP file (reader status {int(status)})", path=str(path))
    units = _step_units(reader)
    n = reader.TransferRoots()
    if n == 0:
        raise ReadFailed("the STEP file has no transferable shape", path=str(path))
    return reader.OneShape(), units


def read_iges_shape(path: str):
    """Read an IGES file with OCP's IGES reader; returns ``(shape, units_in_file)``."""
    from OCP.IFSelect import IFSelect_RetDone
    from OCP.IGESControl import IGESControl_Reader
    from OCP.Interface import Interface_Static

    Interface_Static.SetCVal_s("xstep.cascade.unit", "MM")
    reader = IGESControl_Reader()
    status = reader.ReadFile(str(path))
    if status != IFSelect_RetDone:
        raise ReadFailed(f"not a readable IGES file (reader status {int(status)})", path=str(path))
    units = ""
    try:
        model = reader.IGESModel()
        gs = model.GlobalSection()
        units = gs.UnitName().ToCString().upper() if gs.UnitName() else ""
    except Exception:  # noqa: BLE001 - unit name is informative only
        pass
    reader.TransferRoots()
    if reader.NbShapes() == 0:
        raise ReadFailed("the IGES file has no transferable shape", path=str(path))
    return reader.OneShape(), units


def read_brep_shape(path: str):
    from OCP.BRep import BRep_Builder
    from OCP.BRepTools import BRepTools
    from OCP.TopoDS import TopoDS_Shape

    shape = TopoDS_Shape()
    ok = BRepTools.Read_s(shape, str(path), BRep_Builder())
    if not ok or shape.IsNull():
        raise ReadFailed("not a readable BREP file", path=str(path))
    return shape, "MM"


def read_stl_shape(path: str):
    """An STL file as a shape holding one triangulated face (mesh only, no B-rep)."""
    from OCP.BRep import BRep_Builder
    from OCP.RWStl import RWStl
    from OCP.TopoDS import TopoDS_Face

    tri = RWStl.ReadFile_s(str(path))
    if tri is None or tri.NbTriangles() == 0:
        raise ReadFailed("not a readable STL file (no triangles)", path=str(path))
    face = TopoDS_Face()
    builder = BRep_Builder()
    builder.MakeFace(face, tri)
    return face, ""


def read_shape(path: str | os.PathLike, *, require_surfaces: bool = True) -> Part:
    """Read any supported CAD file.

    Parameters
    ----------
    path : path-like
        ``.step/.stp``, ``.iges/.igs``, ``.brep``, ``.stl``.
    require_surfaces : bool, keyword-only
        Reject files that hold only curves or points (default).

    Raises
    ------
    ReadFailed
        Missing, empty, unreadable or shapeless files; curves-only files.
    UnsupportedFormat
        Any other extension.
    """
    path = str(path)
    fmt = format_of(path)
    _check_file(path)
    reader = {"STEP": read_step_shape, "IGES": read_iges_shape, "BREP": read_brep_shape,
              "STL": read_stl_shape}[fmt]
    try:
        shape, units = reader(path)
    except ReadFailed:
        raise
    except Exception as e:  # noqa: BLE001 - OCP raises Standard_Failure subclasses
        raise ReadFailed(f"{fmt} reader failed: {e}", path=path) from e
    if require_surfaces and fmt != "STL":
        _require_surfaces(shape, path, fmt=fmt)
    return Part(shape=shape, path=path, format=fmt, units_in_file=units)
