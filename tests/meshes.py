"""Small triangle meshes for the drop-cutter, waterline and finishing tests (mm)."""
from __future__ import annotations

import numpy as np


def grid_mesh(X, Y, Z) -> np.ndarray:
    """Two triangles per quad of a height field given on a regular (n, m) grid."""
    P = np.stack([X, Y, Z], -1)
    a, b, c, d = P[:-1, :-1], P[1:, :-1], P[1:, 1:], P[:-1, 1:]
    return np.ascontiguousarray(np.concatenate([np.stack([a, b, c], -2).reshape(-1, 3, 3),
                                                np.stack([a, c, d], -2).reshape(-1, 3, 3)]))


def terrain(n=30, size=50.0, seed=0, noise=0.3) -> np.ndarray:
    """A wavy, noisy height field over [0, size]^2 (2 (n-1)^2 triangles)."""
    rng = np.random.default_rng(seed)
    x = np.linspace(0, size, n)
    X, Y = np.meshgrid(x, x)
    Z = 5 * np.sin(X / 7) * np.cos(Y / 5) + rng.normal(0, noise, X.shape)
    return grid_mesh(X, Y, Z)


def uv_sphere(r=10.0, nu=32, nv=16, centre=(0.0, 0.0, 0.0)) -> np.ndarray:
    """A closed latitude/longitude sphere; vertices lie on the sphere, rings at cos-spaced z."""
    th = np.linspace(0, np.pi, nv + 1)
    ph = np.linspace(0, 2 * np.pi, nu + 1)
    T, P = np.meshgrid(th, ph, indexing="ij")
    X = np.stack([r * np.sin(T) * np.cos(P), r * np.sin(T) * np.sin(P), r * np.cos(T)], -1)
    X = X + np.asarray(centre, float)
    a, b, c, d = X[:-1, :-1], X[1:, :-1], X[1:, 1:], X[:-1, 1:]
    t = np.concatenate([np.stack([a, b, c], -2).reshape(-1, 3, 3),
                        np.stack([a, c, d], -2).reshape(-1, 3, 3)])
    area = np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1)
    return np.ascontiguousarray(t[area > 1e-12])


def box(x0, y0, z0, x1, y1, z1) -> np.ndarray:
    """A closed axis-aligned box, 12 triangles."""
    v = np.array([[x0, y0, z0], [x1, y0, z0], [x1, y1, z0], [x0, y1, z0],
                  [x0, y0, z1], [x1, y0, z1], [x1, y1, z1], [x0, y1, z1]])
    f = [(0, 2, 1), (0, 3, 2), (4, 5, 6), (4, 6, 7), (0, 1, 5), (0, 5, 4),
         (1, 2, 6), (1, 6, 5), (2, 3, 7), (2, 7, 6), (3, 0, 4), (3, 4, 7)]
    return np.ascontiguousarray(v[np.array(f)])


def cone(radius=10.0, height=10.0, n=24) -> np.ndarray:
    """A cone with its apex up at (0, 0, height) over a disc at z = 0 (fan + base)."""
    ph = np.linspace(0, 2 * np.pi, n + 1)[:-1]
    rim = np.column_stack([radius * np.cos(ph), radius * np.sin(ph), np.zeros(n)])
    apex = np.array([0.0, 0.0, height])
    centre = np.zeros(3)
    tris = []
    for i in range(n):
        j = (i + 1) % n
        tris.append([rim[i], rim[j], apex])
        tris.append([rim[j], rim[i], centre])
    return np.ascontiguousarray(np.array(tris))


def sample_triangles(tris, n_per_edge=24) -> np.ndarray:
    """Points covering every triangle (vertices, edges and interior), (K, 3)."""
    u = np.linspace(0, 1, n_per_edge)
    U, V = np.meshgrid(u, u)
    m = U + V <= 1 + 1e-12
    U, V = U[m], V[m]
    t = np.asarray(tris)
    P = t[:, None, 0] + U[None, :, None] * (t[:, None, 1] - t[:, None, 0]) + \
        V[None, :, None] * (t[:, None, 2] - t[:, None, 0])
    return P.reshape(-1, 3)
