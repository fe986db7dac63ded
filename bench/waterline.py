"""Waterline speed: chipload vs OpenCAMLib's Waterline on real CAD meshes.

Each mesh is sliced at three heights (a quarter, a half and three quarters up the part)
with the same cutter and fibre sampling; runs alternate and medians of ``--repeat`` runs
are reported with the loop counts of both and the ratio of the times (our time includes
building the grid index).

    .venv/bin/python bench/waterline.py [--repeat 3] [--sampling 0.5] [--mesh NAME] [--cutter SPEC]
"""
from __future__ import annotations

import argparse

from _common import MESHES, OclMesh, load_mesh, median, now

from cam.cutters import parse_cutter
from cam.dropcutter import MeshIndex
from cam.waterline import waterline

CUTTERS = ["flat:6", "ball:6", "bull:6:1", "vee:6:90"]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--sampling", type=float, default=0.5)
    ap.add_argument("--mesh", action="append", choices=sorted(MESHES))
    ap.add_argument("--cutter", action="append")
    a = ap.parse_args(argv)
    meshes = a.mesh or list(MESHES)
    cutters = [parse_cutter(c) for c in (a.cutter or CUTTERS)]
    print(f"{'mesh':<16}{'cutter':<10}{'tris':>8}{'z':>9}{'ours s':>9}{'OCL s':>9}{'ratio':>8}"
          f"  loops ours/OCL")
    warm = load_mesh(meshes[0])
    for c in cutters:
        waterline(warm, c, float(warm[:, :, 2].mean()), sampling=5.0)
    for name in meshes:
        tris = load_mesh(name)
        om = OclMesh(tris)
        z0, z1 = float(tris[:, :, 2].min()), float(tris[:, :, 2].max())
        for c in cutters:
            for f in (0.25, 0.5, 0.75):
                z = z0 + f * (z1 - z0)
                t_ours, t_ocl = [], []
                for _ in range(a.repeat):
                    t0 = now()
                    loops = waterline(MeshIndex(tris, c), c, z, sampling=a.sampling)
                    t_ours.append(now() - t0)
                    ref, to = om.waterline(c, z, sampling=a.sampling)
                    t_ocl.append(to)
                mo, mc = median(t_ours), median(t_ocl)
                print(f"{name:<16}{c.spec():<10}{len(tris):>8}{z:>9.2f}{mo:>9.3f}{mc:>9.3f}"
                      f"{mc / mo:>7.1f}x  {len(loops)}/{len(ref)}", flush=True)


if __name__ == "__main__":
    main()
