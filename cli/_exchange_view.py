"""Readable tables for the exchange commands (``info``, ``check``, ``convert``)."""
from __future__ import annotations

import click

_COUNT_KEYS = ("solids", "shells", "faces", "edges", "vertices")


def _num(v) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.10g}"
    return str(v)


def box_text(box) -> str:
    if not box:
        return "(empty)"
    lo, hi = box[:3], box[3:]
    size = [b - a for a, b in zip(lo, hi)]
    return (f"[{', '.join(f'{x:.6g}' for x in lo)}] .. [{', '.join(f'{x:.6g}' for x in hi)}]"
            f"  size {' x '.join(f'{x:.6g}' for x in size)} mm")


def figures_table(rep: dict) -> list[str]:
    rows = [("file", rep["file"]), ("format", rep["format"]), ("units in file", rep["units_in_file"] or "(none)")]
    rows += [(k, _num(rep[k])) for k in _COUNT_KEYS]
    rows += [("volume", f"{_num(rep['volume_mm3'])} mm3 (closed solids)"), ("area", f"{_num(rep['area_mm2'])} mm2"),
             ("box", box_text(rep["bbox_mm"])), ("valid", "yes" if rep["valid"] else "NO (BRepCheck)"),
             ("surface types", ", ".join(f"{k} {v}" for k, v in rep["surface_types"].items()) or "(no faces)")]
    w = max(len(k) for k, _ in rows)
    return [f"{k.ljust(w)}  {v}" for k, v in rows]


def check_table(rep: dict) -> list[str]:
    lines = figures_table(rep)
    libs = rep["libraries"]
    names = list(libs)
    fields = list(_COUNT_KEYS) + ["volume_mm3", "area_mm2", "bbox_mm", "valid"]
    differing = {d["field"] for d in rep["disagreements"]}
    lines.append("")
    lines.append(f"{'field':14s} {names[0]:>28s} {names[1]:>28s}")
    for f in fields + ["surface_types"]:
        a, b = libs[names[0]][f], libs[names[1]][f]
        if f == "bbox_mm":
            a = "…" if a is None else f"{a[0]:.6g}..{a[3]:.6g} (x)"
            b = "…" if b is None else f"{b[0]:.6g}..{b[3]:.6g} (x)"
        elif f == "surface_types":
            a, b = sum(a.values()), sum(b.values())
        mark = "  <-- differs" if f in differing else ""
        lines.append(f"{f:14s} {_num(a):>28s} {_num(b):>28s}{mark}")
    if rep["agree"]:
        lines.append("result: build123d and cadquery agree" + ("" if rep["valid"] else "; but the shape is INVALID"))
    else:
        lines.append("result: DISAGREE on " + ", ".join(d["field"] for d in rep["disagreements"]))
    return lines


def echo_lines(lines) -> None:
    for ln in lines:
        click.echo(ln)
