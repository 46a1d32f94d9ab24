#!/usr/bin/env python3
"""One cold run of a peer curvature estimator on a mesh file, as `xtoon analyze` is run.

    peer.py meshlab MESH [--mean-out FILE.npy]
    peer.py igl MESH [--mean-out FILE.npy]

meshlab: pymeshlab's `compute_scalar_by_discrete_curvature_per_vertex` (mean curvature, the
cotangent formula of Meyer et al. 2003). igl: libigl's `principal_curvature` (a quadric fit
over a 5-ring, Panozzo et al. 2010), mean = (k1 + k2) / 2. Prints one JSON line:
{"tool":..,"vertices":N,"faces":M,"seconds":{"load":..,"curvature":..}}; with --mean-out,
saves the per-vertex mean curvature in file order (sign as the tool gives it).
"""

import json
import sys
import time

import numpy as np


def run_meshlab(path):
    import pymeshlab

    start = time.perf_counter()
    ms = pymeshlab.MeshSet()
    ms.load_new_mesh(path)
    load = time.perf_counter() - start
    start = time.perf_counter()
    ms.compute_scalar_by_discrete_curvature_per_vertex(curvaturetype="Mean Curvature")
    curvature = time.perf_counter() - start
    m = ms.current_mesh()
    # The closure keeps the MeshSet alive: its meshes go with it.
    return load, curvature, m.vertex_number(), m.face_number(), lambda: ms.current_mesh().vertex_scalar_array()


def run_igl(path):
    import igl

    start = time.perf_counter()
    v, f = igl.read_triangle_mesh(path)
    f = np.ascontiguousarray(f, dtype=np.int64)
    load = time.perf_counter() - start
    start = time.perf_counter()
    _, _, k1, k2, _ = igl.principal_curvature(v, f)
    curvature = time.perf_counter() - start
    return load, curvature, len(v), len(f), lambda: 0.5 * (k1 + k2)


def main():
    if len(sys.argv) < 3 or sys.argv[1] not in ("meshlab", "igl"):
        sys.exit(__doc__)
    tool, path = sys.argv[1], sys.argv[2]
    load, curvature, vertices, faces, mean = (run_meshlab if tool == "meshlab" else run_igl)(path)
    if "--mean-out" in sys.argv:
        np.save(sys.argv[sys.argv.index("--mean-out") + 1], np.asarray(mean(), dtype=np.float64))
    print(json.dumps({
        "tool": tool,
        "vertices": vertices,
        "faces": faces,
        "seconds": {"load": load, "curvature": curvature},
    }))


if __name__ == "__main__":
    main()
