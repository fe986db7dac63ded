"""Waterline loops: closed, simple, touching but not cutting, right count at degenerate heights."""
from __future__ import annotations

import math

import numpy as np
import pytest
import shapely

from cam.cutters import Ball, Bull, Flat, Vee
from cam.dropcutter import MeshIndex, drop_cutter
from cam.errors import InvalidInput
from cam.waterline import waterline
from meshes import box, sample_triangles, terrain, uv_sphere
from ocl_oracle import OclMesh

CUTTERS = [Flat(6), Ball(6), Bull(6, 1), Vee(6, 90)]


def frame(outer=30.0, inner=16.0, h=8.0):
    """A square frame (a box with a through pocket): 4 boxes around a square hole."""
    a, b = outer / 2, inner / 2
    return np.concatenate([box(-a, -a, 0, a, -b, h), box(-a, b, 0, a, a, h),
                           box(-a, -b, 0, -b, b, h), box(b, -b, 0, a, b, h)])


def stepped():
    """A base block with a boss on top: the boss's bottom ring lies in the base's top facet."""
    return np.concatenate([box(-15, -10, 0, 15, 10, 5), box(-5, -5, 5, 5, 5, 12)])


def _check_loops(tris, cutter, loops, z):
    idx = MeshIndex(tris, cutter)
    for L in loops:
        assert L.ndim == 2 and L.shape[1] == 3 and len(L) >= 4
        assert np.array_equal(L[0], L[-1]), "loop not closed"
        assert np.all(L[:, 2] == z)
        ring = shapely.LinearRing(L[:-1, :2])
        assert ring.is_simple, "self-intersecting loop"
        # every vertex is a CL point where the cutter at height z touches without cutting
        d = idx.drop(np.ascontiguousarray(L[:-1, :2]), floor=-np.inf)
        assert np.all(d <= z + 1e-9)
        # and it is tight: a step of 1e-5 mm toward the material (on the right) touches
        t = np.roll(L[:-1, :2], -1, axis=0) - np.roll(L[:-1, :2], 1, axis=0)
        right = np.column_stack([t[:, 1], -t[:, 0]]) / np.linalg.norm(t, axis=1)[:, None]
        inward = idx.drop(np.ascontiguousarray(L[:-1, :2] + 1e-5 * right), floor=-np.inf)
        assert np.mean(inward >= z - 1e-9) > 0.95
    polys = [shapely.Polygon(L[:, :2]) for L in loops]
    for i in range(len(polys)):
        for j in range(i + 1, len(polys)):
            assert not polys[i].boundary.intersects(polys[j].boundary), "loops cross each other"


@pytest.mark.parametrize("cutter", CUTTERS, ids=str)
@pytest.mark.parametrize("case,zs,count", [
    ("box-top", [8.0], 1),                 # z exactly at a horizontal facet
    ("box-bottom", [0.0], 1),              # ... and at the bottom facet
    ("box-mid", [3.7], 1),
    ("frame-top", [8.0], 2),               # outer and pocket loops
    ("frame-mid", [4.0], 2),
    ("stepped", [5.0], 1),                 # base top facet + ring of boss vertices
    ("stepped-boss", [12.0, 8.0], 1),
    ("sphere-ring", [10 * math.cos(math.pi * 5 / 16), 10 * math.cos(math.pi * 8 / 16)], 1),
    ("two-boxes", [2.0, 6.0], 2),
])
def test_loop_count_at_degenerate_heights(cutter, case, zs, count):
    tris = {"box-top": box(-10, -8, 0, 10, 8, 8), "box-bottom": box(-10, -8, 0, 10, 8, 8),
            "box-mid": box(-10, -8, 0, 10, 8, 8), "frame-top": frame(), "frame-mid": frame(),
            "stepped": stepped(), "stepped-boss": stepped(), "sphere-ring": uv_sphere(nu=32, nv=16),
            "two-boxes": np.concatenate([box(-20, -5, 0, -8, 5, 6), box(8, -5, 0, 20, 5, 6)])}[case]
    for z in zs:
        loops = waterline(tris, cutter, z, sampling=0.25)
        assert len(loops) == count, (case, z, [len(L) for L in loops])
        _check_loops(tris, cutter, loops, z)


def test_box_loop_is_the_offset_rectangle():
    w, h, R = 20.0, 16.0, 3.0
    tris = box(-w / 2, -h / 2, 0, w / 2, h / 2, 8)
    (L,) = waterline(tris, Flat(2 * R), 4.0, sampling=0.1)
    area = (w + 2 * R) * (h + 2 * R) - (4 - math.pi) * R * R
    poly = shapely.Polygon(L[:, :2])
    assert poly.area == pytest.approx(area, rel=2e-3)
    assert poly.area <= area + 1e-9  # chords cut inside the rounded corners
    # the material is on the right: an island's loop runs clockwise
    assert not shapely.LinearRing(L[:-1, :2]).is_ccw
    # every vertex lies on the offset outline: on the straight sides exactly R from the box
    d = shapely.Polygon([(-w / 2, -h / 2), (w / 2, -h / 2), (w / 2, h / 2), (-w / 2, h / 2)])
    dist = np.array([d.distance(shapely.Point(p)) for p in L[:, :2]])
    np.testing.assert_allclose(dist, R, atol=1e-9)


def _point_triangle_distance(p, tris):
    """Exact Euclidean distance from point p (3,) to each triangle (M, 3, 3)."""
    # sample-free: project onto the plane, else onto the nearest edge
    a, b, c = tris[:, 0], tris[:, 1], tris[:, 2]
    n = np.cross(b - a, c - a)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    dist_plane = np.einsum("ij,ij->i", p - a, n)
    q = p - dist_plane[:, None] * n
    inside = np.ones(len(tris), bool)
    for u, v in ((a, b), (b, c), (c, a)):
        inside &= np.einsum("ij,ij->i", np.cross(v - u, q - u), n) >= 0
    best = np.where(inside, np.abs(dist_plane), np.inf)
    for u, v in ((a, b), (b, c), (c, a)):
        e = v - u
        t = np.clip(np.einsum("ij,ij->i", p - u, e) / np.einsum("ij,ij->i", e, e), 0, 1)
        best = np.minimum(best, np.linalg.norm(u + t[:, None] * e - p, axis=1))
    return best


@pytest.mark.parametrize("z", [2.0, 6.5, -3.0])
def test_ball_centre_is_exactly_one_radius_from_the_mesh(z):
    tris = uv_sphere(r=10, nu=20, nv=10)
    R = 3.0
    loops = waterline(tris, Ball(2 * R), z, sampling=0.3)
    assert len(loops) == 1
    pts = loops[0][:-1]
    d = np.array([_point_triangle_distance(p + [0, 0, R], tris).min() for p in pts])
    if z >= 0:
        # the ball rests against the mesh at every crossing: distance R, to ~1e-9
        np.testing.assert_allclose(d, R, atol=1e-8)
    else:
        # below the equator the loop is the silhouette of the overhang: never closer than R
        assert d.min() >= R - 1e-9


@pytest.mark.parametrize("cutter", CUTTERS, ids=str)
def test_no_mesh_point_inside_the_cutter(cutter):
    tris = terrain(n=12, size=40.0)
    z = 1.0
    loops = waterline(tris, cutter, z, sampling=0.5)
    assert loops
    P = sample_triangles(tris, 16)
    for L in loops:
        for x, y in L[::7, :2]:
            r = np.hypot(P[:, 0] - x, P[:, 1] - y)
            m = r <= cutter.radius
            if m.any():
                assert (P[m, 2] - cutter.height(r[m])).max() <= z + 1e-9


def test_agrees_with_opencamlib_at_a_generic_height():
    tris = uv_sphere(r=10, nu=24, nv=12)
    c = Bull(6, 1)
    z = 3.3
    mine = waterline(tris, c, z, sampling=0.2)
    ref, _ = OclMesh(tris).waterline(c, z, sampling=0.2)
    assert len(mine) == 1 and len(ref) == 1
    a = shapely.Polygon(mine[0][:, :2]).area
    b = shapely.Polygon(ref[0][:, :2]).area
    assert a == pytest.approx(b, rel=2e-3)
    # OpenCAMLib's points lie on our loop (both are exact at fibre crossings)
    ring = shapely.LinearRing(mine[0][:-1, :2])
    gap = max(ring.distance(shapely.Point(p)) for p in ref[0][:, :2])
    assert gap < 0.01


def test_empty_and_bad_input():
    tris = box(0, 0, 0, 10, 10, 5)
    assert waterline(tris, Ball(6), 5.5, sampling=0.5) == []
    assert waterline(np.zeros((0, 3, 3)), Ball(6), 0.0, sampling=0.5) == []
    for bad in (0, -1, float("nan"), "x"):
        with pytest.raises(InvalidInput, match="sampling"):
            waterline(tris, Ball(6), 1.0, sampling=bad)
    with pytest.raises(InvalidInput, match="finite"):
        waterline(tris, Ball(6), float("inf"), sampling=0.5)
    with pytest.raises(InvalidInput, match="different cutter"):
        waterline(MeshIndex(tris, Ball(6)), Flat(6), 1.0, sampling=0.5)


def test_tiny_part():
    tris = box(0, 0, 0, 0.01, 0.01, 0.01)
    loops = waterline(tris, Ball(0.1), 0.005, sampling=0.005)
    assert len(loops) == 1
    assert drop_cutter(tris, Ball(0.1), loops[0][:-1, :2]).max() <= 0.005 + 1e-9


@pytest.mark.xfail(strict=True, reason="OpenCAMLib 2023.01 Waterline breaks the loops into fragments "
                                       "when z lies exactly on horizontal facets")
def test_canary_opencamlib_waterline_at_a_horizontal_facet():
    tris = frame()
    ref, _ = OclMesh(tris).waterline(Ball(6), 8.0, sampling=0.25)
    assert len(ref) == 2  # outer and pocket loop, as ours (test_loop_count_at_degenerate_heights)
