#!/usr/bin/env python3
"""Writes the benchmark meshes as OBJ files, with the exact mean curvature beside each.

Irregular (jittered) tori around z, major radius 1 and minor radius 0.4, sampled like
`xtoon_geometry::shapes::tessellate(Surface::Torus, columns, rows, Jittered { amount: 0.5 })`:
every vertex's two parameters are moved by up to a quarter of a grid step, quads are split
along alternating diagonals, faces wind outward. For each mesh NAME the script writes
NAME.obj and NAME.mean.npy (the exact H = (k1 + k2) / 2 at each vertex, in file order).

    make_meshes.py OUT_DIR            the 524,288-vertex torus (1024 x 512), the same torus
                                      with its vertex order shuffled (faces re-indexed, face
                                      order kept), and the 2,097,152-vertex torus (2048 x 1024)
    make_meshes.py OUT_DIR --small    a 32,768-vertex torus and its shuffle (a quick try-out)

Generated files stay out of the repository (use /tmp or similar).
"""

import os
import sys

import numpy as np

MAJOR, MINOR = 1.0, 0.4


def jittered_torus(columns, rows, seed):
    rng = np.random.default_rng(seed)
    i = np.arange(columns)
    j = np.arange(rows)
    s = (i[None, :] + 0.5 * (rng.random((rows, columns)) - 0.5)) / columns
    t = (j[:, None] + 0.5 * (rng.random((rows, columns)) - 0.5)) / rows
    phi, v = 2 * np.pi * s, 2 * np.pi * t
    ring = MAJOR + MINOR * np.cos(v)
    positions = np.stack(
        [ring * np.cos(phi), ring * np.sin(phi), MINOR * np.sin(v)], axis=-1
    ).reshape(-1, 3)
    k_tube = 1.0 / MINOR
    k_ring = np.cos(v) / ring
    mean = (0.5 * (k_tube + k_ring)).reshape(-1)

    def vid(r, c):
        return (r % rows) * columns + (c % columns)

    r, c = np.meshgrid(np.arange(rows), np.arange(columns), indexing="ij")
    a, b, cc, d = vid(r, c), vid(r, c + 1), vid(r + 1, c + 1), vid(r + 1, c)
    flip = ((r + c) % 2 == 1)[..., None]
    # Outward winding: (a, b, c) counter-clockwise seen from outside.
    first = np.where(flip, np.stack([a, b, d], -1), np.stack([a, b, cc], -1))
    second = np.where(flip, np.stack([b, cc, d], -1), np.stack([a, cc, d], -1))
    faces = np.stack([first, second], axis=2).reshape(-1, 3)
    # Check the winding against the exact outward normal once.
    p = positions[faces]
    n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    normal_at = np.stack(
        [np.cos(v) * np.cos(phi), np.cos(v) * np.sin(phi), np.sin(v)], axis=-1
    ).reshape(-1, 3)
    if np.einsum("ij,ij->", n, normal_at[faces[:, 0]]) < 0:
        faces = faces[:, [0, 2, 1]]
    return positions, faces, mean


def shuffled(positions, faces, mean, seed):
    rng = np.random.default_rng(seed)
    order = rng.permutation(len(positions))  # new vertex k is old vertex order[k]
    new_of_old = np.empty_like(order)
    new_of_old[order] = np.arange(len(order))
    return positions[order], new_of_old[faces], mean[order]


def write_obj(path, positions, faces):
    with open(path, "w") as out:
        out.write("# jittered torus, major 1, minor 0.4\n")
        # The f32 values the loader will read, printed to round-trip.
        np.savetxt(out, positions.astype(np.float32), fmt="v %.9g %.9g %.9g")
        np.savetxt(out, faces + 1, fmt="f %d %d %d")


def save(out_dir, name, positions, faces, mean):
    path = os.path.join(out_dir, name + ".obj")
    write_obj(path, positions, faces)
    np.save(os.path.join(out_dir, name + ".mean.npy"), mean.astype(np.float64))
    print(f"{path}: {len(positions)} vertices, {len(faces)} triangles")


def main():
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    out_dir = sys.argv[1]
    os.makedirs(out_dir, exist_ok=True)
    sizes = [(256, 128, "torus32k")] if "--small" in sys.argv else [
        (1024, 512, "torus524k"),
        (2048, 1024, "torus2m"),
    ]
    for columns, rows, name in sizes:
        positions, faces, mean = jittered_torus(columns, rows, seed=columns)
        save(out_dir, name, positions, faces, mean)
        if name != "torus2m":
            save(out_dir, name + "_shuffled", *shuffled(positions, faces, mean, seed=7))


if __name__ == "__main__":
    main()
