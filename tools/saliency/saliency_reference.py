#!/usr/bin/env python3
"""Exact mesh saliency (Lee, Varshney, Jacobs 2005) in vectorised numpy/scipy: the peer that
`xtoon analyze --saliency-mode exact` is timed against (tools/saliency/compare.sh).

It follows the definition of crates/xtoon_geometry/src/saliency/mod.rs (raw normalization):
Gaussian-weighted means of the mean curvature over every vertex within 2 sigma, eight widths
(2..12 eps), centre-surround differences for five scales, Itti's (M - mean local maxima)^2
weighting with 1-ring local maxima, min-max normalization. The curvature is read from the
CSV `xtoon analyze` wrote (its `mean` column), so both compute saliency from the same input.
One difference, stated: the principal frame of eps's bounding box is weighted by barycentric
vertex areas here, by mixed (Voronoi) areas in xtoon, so eps can differ in its last digits.

Usage: saliency_reference.py MESH.obj XTOON.csv
Prints one JSON line: {"vertices":N,"pairs":P,"seconds":S,"max_abs_diff":D}
where seconds covers the saliency computation only (as xtoon's `seconds.saliency`), and
max_abs_diff compares with the CSV's `saliency` column when there is one.
"""

import json
import sys
import time

import numpy as np
from scipy.spatial import cKDTree

EPSILON = 0.003
SCALES = [2.0, 3.0, 4.0, 5.0, 6.0]
NOISE_FLOOR = 1e-6
TIE = 1e-9


def load_obj(path):
    vertices, faces = [], []
    with open(path) as f:
        for line in f:
            if line.startswith("v "):
                vertices.append([float(t) for t in line.split()[1:4]])
            elif line.startswith("f "):
                ids = [int(t.split("/")[0]) for t in line.split()[1:]]
                ids = [i - 1 if i > 0 else len(vertices) + i for i in ids]
                for k in range(1, len(ids) - 1):
                    faces.append([ids[0], ids[k], ids[k + 1]])
    return np.array(vertices, dtype=np.float64), np.array(faces, dtype=np.int64)


def principal_diagonal(p, faces):
    a, b, c = p[faces[:, 0]], p[faces[:, 1]], p[faces[:, 2]]
    area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)
    w = np.zeros(len(p))
    for k in range(3):
        np.add.at(w, faces[:, k], area / 3.0)
    origin = (w[:, None] * p).sum(0) / w.sum()
    d = p - origin
    cov = (w[:, None, None] * d[:, :, None] * d[:, None, :]).sum(0)
    _, axes = np.linalg.eigh(cov)
    q = d @ axes
    return np.linalg.norm(q.max(0) - q.min(0))


def saliency(p, faces, curvature):
    p = p / np.linalg.norm(p.max(0) - p.min(0))
    eps = EPSILON * principal_diagonal(p, faces)
    c = np.where(np.isfinite(curvature), curvature, 0.0)
    n = len(p)
    pairs = cKDTree(p).query_pairs(24.0 * eps, output_type="ndarray")
    i, j = pairs[:, 0], pairs[:, 1]
    d2 = ((p[i] - p[j]) ** 2).sum(1)

    def gaussian_mean(sigma):
        w = np.exp(-d2 / (2.0 * sigma * sigma)) * (d2 < (2.0 * sigma) ** 2)
        num = c + np.bincount(i, w * c[j], n) + np.bincount(j, w * c[i], n)
        den = 1.0 + np.bincount(i, w, n) + np.bincount(j, w, n)
        return num / den

    means = {k: gaussian_mean(k * eps) for k in [2, 3, 4, 5, 6, 8, 10, 12]}
    edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    a, b = np.concatenate([edges[:, 0], edges[:, 1]]), np.concatenate([edges[:, 1], edges[:, 0]])
    noise = NOISE_FLOOR * np.abs(c).max()
    total = np.zeros(n)
    for k in SCALES:
        s = np.abs(means[int(k)] - means[int(2 * k)])
        lo, hi = s.min(), s.max()
        if not (hi - lo > noise):
            continue
        s = (s - lo) / (hi - lo)
        neighbour_max = np.full(n, -np.inf)
        np.maximum.at(neighbour_max, a, s[b])
        local = neighbour_max <= s + TIE
        local[np.argmax(s >= 1.0)] = False
        mean_local = s[local].mean() if local.any() else 0.0
        total += (1.0 - mean_local) ** 2 * s
    lo, hi = total.min(), total.max()
    out = (total - lo) / (hi - lo) if hi > lo else np.zeros(n)
    return out, len(pairs)


def main():
    mesh, csv = sys.argv[1], sys.argv[2]
    p, faces = load_obj(mesh)
    table = np.genfromtxt(csv, delimiter=",", names=True)
    start = time.perf_counter()
    s, pairs = saliency(p, faces, table["mean"])
    seconds = time.perf_counter() - start
    result = {"vertices": len(p), "pairs": int(pairs), "seconds": seconds}
    if "saliency" in table.dtype.names:
        result["max_abs_diff"] = float(np.abs(s - table["saliency"]).max())
    print(json.dumps(result))


if __name__ == "__main__":
    main()
