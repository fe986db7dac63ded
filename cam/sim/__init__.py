"""Verification of a tool path: stock simulation, comparison with the part, safety checks.

* :mod:`cam.sim.heightmap` - the stock as a z-buffer (:class:`HeightMap`) on a regular grid;
* :mod:`cam.sim.sweep` - numba kernels sweeping the exact cutter profile along each move
  (:func:`simulate`);
* :mod:`cam.sim.raster` - the part's height map from a triangle tessellation;
* :mod:`cam.sim.compare` - stock against part: gouge, leftover, regions;
* :mod:`cam.sim.safety` - rapids through material, moves outside the envelope, plunges.

numpy, scipy and numba only; everything in millimetres.
"""
from cam.sim.heightmap import HeightMap
from cam.sim.sweep import simulate

__all__ = ["HeightMap", "simulate"]
