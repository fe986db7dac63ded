"""Developable flattening: exact unrolling, developable surfaces, sheet metal, distortion.

Modules
-------
classify    developability of a face (analytic class or Gaussian curvature of samples)
unroll      exact isometric maps of planes, cylinders, cones and ruled strips
devsurf     the developable surface spanning two space curves
sheetmetal  bend allowance, K-factor conventions, unfolding over the face graph
distortion  per-triangle singular values -> edge strain, area ratio, angle error
lscm, arap  flattening of non-developable meshes (scipy.sparse)
"""
