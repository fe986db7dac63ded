"""Build the bundled sample parts with build123d and write them as STEP files.

Run from the checkout: ``.venv/bin/python examples/make_examples.py``. The STEP files are
committed, so nothing else needs this script; it documents how they were made and lets
anyone rebuild them. Dimensions are listed in ``examples/README.md`` (keep both in step).

Conventions: Z up, millimetres, origin at each part's lower-left-bottom corner (the minimum
corner of its bounding box is (0, 0, 0)).
"""
from __future__ import annotations

import math
import sys
from pathlib import Path

from build123d import (Align, Box, Cylinder, Edge, Face, Keep, Pos, RectangleRounded, Vector,
                       Wire, export_step, extrude, split)

HERE = Path(__file__).resolve().parent

# --- prismatic.step -----------------------------------------------------------------------
BLOCK = (80.0, 60.0, 25.0)          # x, y, z; outer vertical corners rounded
BLOCK_CORNER_R = 6.0
POCKET_CENTRE = (40.0, 35.0)
POCKET = (40.0, 25.0, 8.0)          # length x, width y, depth
POCKET_CORNER_R = 4.0
ISLAND_D = 10.0                      # round island at the pocket centre, top at z = 25
THROUGH_HOLES = [(10.0, 10.0), (70.0, 10.0), (10.0, 50.0), (70.0, 50.0)]
THROUGH_D = 6.0
BLIND_HOLE = (40.0, 10.0)
BLIND_D, BLIND_DEPTH = 10.0, 10.0


def prismatic():
    """The 80 x 60 x 25 block: rounded outline, pocket with an island, 4 through + 1 blind hole."""
    lx, ly, lz = BLOCK
    part = extrude(Pos(lx / 2, ly / 2) * RectangleRounded(lx, ly, BLOCK_CORNER_R), lz)
    px, py = POCKET_CENTRE
    pl, pw, pd = POCKET
    part -= Pos(px, py, lz - pd) * extrude(RectangleRounded(pl, pw, POCKET_CORNER_R), pd)
    part += Pos(px, py, lz - pd) * Cylinder(ISLAND_D / 2, pd, align=(Align.CENTER, Align.CENTER, Align.MIN))
    for x, y in THROUGH_HOLES:
        part -= Pos(x, y, 0) * Cylinder(THROUGH_D / 2, lz, align=(Align.CENTER, Align.CENTER, Align.MIN))
    bx, by = BLIND_HOLE
    part -= Pos(bx, by, lz - BLIND_DEPTH) * Cylinder(BLIND_D / 2, BLIND_DEPTH,
                                                       align=(Align.CENTER, Align.CENTER, Align.MIN))
    return part


# --- freeform.step ------------------------------------------------------------------------
FREE_SIZE = 60.0
FREE_MEAN_Z, FREE_AMPL = 20.0, 2.5   # see freeform_height: z stays within 16.0 .. 24.0


def freeform_height(x: float, y: float) -> float:
    """The design height of the freeform top at (x, y) in mm (the B-spline interpolates it)."""
    s = FREE_SIZE
    return (FREE_MEAN_Z + FREE_AMPL * math.sin(2 * math.pi * x / s)
            + 0.8 * FREE_AMPL * math.cos(math.pi * y / s) * math.cos(math.pi * x / s))


def freeform():
    """A 60 x 60 block whose top is a smooth B-spline surface between z ~ 16 and ~ 24."""
    s = FREE_SIZE
    # The surface overhangs the block by 5 mm so the split face cuts cleanly through all four sides.
    n = 13
    grid = [[Vector(-5 + (s + 10) * i / (n - 1), -5 + (s + 10) * j / (n - 1),
                    freeform_height(-5 + (s + 10) * i / (n - 1), -5 + (s + 10) * j / (n - 1)))
             for j in range(n)] for i in range(n)]
    top = Face.make_surface_from_array_of_points(grid, tol=1e-4, min_deg=3, max_deg=5)
    block = Box(s, s, 30.0, align=(Align.MIN, Align.MIN, Align.MIN))
    return split(block, bisect_by=top, keep=Keep.BOTTOM)


# --- bracket.step -------------------------------------------------------------------------
SHEET_T = 2.0
BEND_R = 2.0                          # inner bend radius
BOTTOM_LEG, HEIGHT, TOP_LEG = 30.0, 40.0, 30.0   # outside dimensions (see README)
BRACKET_WIDTH = 40.0
FLANGE_HOLE_D = 6.0
BOTTOM_HOLES = [(12.0, 12.0), (12.0, 28.0)]      # (x, y) in the bottom flange
TOP_HOLES = [(46.0, 12.0), (46.0, 28.0)]         # (x, y) in the top flange


def _xz(x, z):
    return Vector(x, 0.0, z)


def _arc(centre, r, a0, a1):
    cx, cz = centre
    am = 0.5 * (a0 + a1)
    pts = [_xz(cx + r * math.cos(a), cz + r * math.sin(a)) for a in (a0, am, a1)]
    return Edge.make_three_point_arc(*pts)


def bracket():
    """A Z bracket: bottom flange, vertical web, top flange; two 90 degree bends, T = 2, Ri = 2."""
    t, r = SHEET_T, BEND_R
    ro = r + t
    xw = BOTTOM_LEG                    # outside face of the web
    c1 = (xw - t - r, t + r)           # bend 1 axis (bottom, outside at lower right)
    c2 = (xw + r, HEIGHT - t - r)      # bend 2 axis (top, outside at upper left)
    x_end = xw - t + TOP_LEG           # top flange end, leg measured to the web's outside (x = xw - t)
    edges = [
        Edge.make_line(_xz(0, 0), _xz(c1[0], 0)),
        _arc(c1, ro, -math.pi / 2, 0.0),
        Edge.make_line(_xz(xw, c1[1]), _xz(xw, c2[1])),
        _arc(c2, r, math.pi, math.pi / 2),
        Edge.make_line(_xz(c2[0], HEIGHT - t), _xz(x_end, HEIGHT - t)),
        Edge.make_line(_xz(x_end, HEIGHT - t), _xz(x_end, HEIGHT)),
        Edge.make_line(_xz(x_end, HEIGHT), _xz(c2[0], HEIGHT)),
        _arc(c2, ro, math.pi / 2, math.pi),
        Edge.make_line(_xz(xw - t, c2[1]), _xz(xw - t, c1[1])),
        _arc(c1, r, 0.0, -math.pi / 2),
        Edge.make_line(_xz(c1[0], t), _xz(0, t)),
        Edge.make_line(_xz(0, t), _xz(0, 0)),
    ]
    profile = Face(Wire(edges))
    part = extrude(profile, amount=BRACKET_WIDTH, dir=(0, 1, 0))
    for x, y in BOTTOM_HOLES:
        part -= Pos(x, y, 0) * Cylinder(FLANGE_HOLE_D / 2, t, align=(Align.CENTER, Align.CENTER, Align.MIN))
    for x, y in TOP_HOLES:
        part -= Pos(x, y, HEIGHT - t) * Cylinder(FLANGE_HOLE_D / 2, t,
                                                 align=(Align.CENTER, Align.CENTER, Align.MIN))
    return part


PARTS = {"prismatic": prismatic, "freeform": freeform, "bracket": bracket}


def main(out: Path = HERE) -> int:
    for name, build in PARTS.items():
        part = build()
        if not part.is_valid:
            print(f"{name}: built shape is not valid", file=sys.stderr)
            return 1
        bb = part.bounding_box()
        export_step(part, str(out / f"{name}.step"))
        print(f"{name}.step: volume {part.volume:.4f} mm3, area {part.area:.4f} mm2, "
              f"box {bb.min.X:.3f},{bb.min.Y:.3f},{bb.min.Z:.3f} .. {bb.max.X:.3f},{bb.max.Y:.3f},{bb.max.Z:.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main(Path(sys.argv[1]) if len(sys.argv) > 1 else HERE))
