#!/usr/bin/env python3
"""Relative RMS error of H on the accuracy families, xtoon's estimators and the peers on
the same meshes in the same run.

    accuracy.py --xtoon PATH/TO/xtoon --meshes DIR [--peers meshlab,igl] [--chart SVG]

DIR holds NAME.obj and NAME.mean.npy pairs (the exact H per vertex): those of
`XTOON_FAMILIES_OUT=DIR cargo test --release -p xtoon_geometry --test curvature_families
-- --ignored write_family_meshes` (add XTOON_FAMILIES_LARGE=1 for the 524k and 2M tori) or
of make_meshes.py. For each mesh: `xtoon analyze --method default|rusinkiewicz|meyer`, then
pymeshlab's discrete mean curvature (the cotangent formula) and libigl's principal_curvature
(a quadric fit), as peer.py runs them. Prints a Markdown table; the last column is the
default's error over the best of libigl, MeshLab and raw Rusinkiewicz.

With --chart, it also writes an SVG of error against single-thread time per vertex, every
tool's point measured in this run: xtoon's weld + curvature from its `--timings` line
(`RAYON_NUM_THREADS=1`), the peers' curvature call as peer.py times it (one thread).
"""

import argparse
import glob
import json
import math
import os
import subprocess
import sys
import tempfile

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
METHODS = ["default", "rusinkiewicz", "meyer"]


def relative_rms(estimate, exact):
    # NaN marks vertices that are not scored (open boundaries).
    keep = np.isfinite(exact)
    e, x = estimate[keep], exact[keep]
    return float(np.sqrt(np.sum((e - x) ** 2) / np.sum(x ** 2)))


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--xtoon", required=True)
    parser.add_argument("--meshes", required=True)
    parser.add_argument("--peers", default="meshlab,igl")
    parser.add_argument("--chart", help="also write an SVG of error against time per vertex")
    args = parser.parse_args()
    peers = [p for p in args.peers.split(",") if p]
    work = tempfile.mkdtemp(prefix="xtoon-accuracy-")
    names = sorted(os.path.basename(p)[:-4] for p in glob.glob(os.path.join(args.meshes, "*.obj")))
    print("| mesh | vertices | " + " | ".join(f"xtoon {m}" for m in METHODS)
          + "".join(f" | {p}" for p in peers) + " | default / best of igl, MeshLab, raw |")
    print("|---|---:|" + "---:|" * (len(METHODS) + len(peers) + 1))
    points = []
    for name in names:
        mesh = os.path.join(args.meshes, name + ".obj")
        exact = np.load(os.path.join(args.meshes, name + ".mean.npy"))
        errors, seconds = {}, {}
        for method in METHODS:
            csv = os.path.join(work, "out.csv")
            run = subprocess.run([args.xtoon, "analyze", mesh, "-o", csv, "--method", method, "--timings"],
                                 check=True, capture_output=True, text=True,
                                 env=dict(os.environ, RAYON_NUM_THREADS="1"))
            errors[method] = relative_rms(np.loadtxt(csv, delimiter=",", skiprows=1, usecols=2), exact)
            timing = json.loads(run.stdout.strip().splitlines()[-1])["seconds"]
            seconds[method] = timing["weld"] + timing["curvature"]
        for peer in peers:
            npy = os.path.join(work, peer + ".npy")
            run = subprocess.run([sys.executable, os.path.join(HERE, "peer.py"), peer, mesh, "--mean-out", npy],
                                 check=True, capture_output=True, text=True,
                                 env=dict(os.environ, OMP_NUM_THREADS="1", IGL_NUM_THREADS="1"))
            errors[peer] = relative_rms(np.load(npy), exact)
            seconds[peer] = json.loads(run.stdout.strip().splitlines()[-1])["seconds"]["curvature"]
        for tool in METHODS + peers:
            points.append((tool, 1e6 * seconds[tool] / len(exact), errors[tool]))
        best = min(errors[k] for k in ["rusinkiewicz"] + peers)
        cells = " | ".join(f"{100 * errors[k]:.4f} %" for k in METHODS + peers)
        print(f"| {name} | {len(exact):,} | {cells} | {errors['default'] / best:.2f} |", flush=True)
    if args.chart:
        write_chart(args.chart, points, len(names))


COLORS = {"default": "#d62728", "rusinkiewicz": "#1f77b4", "meyer": "#2ca02c",
          "meshlab": "#9467bd", "igl": "#ff7f0e"}
LABELS = {"default": "xtoon default", "rusinkiewicz": "xtoon rusinkiewicz", "meyer": "xtoon meyer",
          "meshlab": "MeshLab (cotangent)", "igl": "libigl (quadric, 5-ring)"}


def write_chart(path, points, meshes):
    """Log-log scatter, one point per tool and mesh, as plain SVG (no plotting library)."""
    width, height, left, right, top, bottom = 960, 640, 80, 220, 50, 60
    xs = [p[1] for p in points if p[1] > 0]
    ys = [p[2] for p in points if p[2] > 0]
    x0, x1 = math.floor(math.log10(min(xs))), math.ceil(math.log10(max(xs)))
    y0, y1 = math.floor(math.log10(min(ys))), math.ceil(math.log10(max(ys)))

    def px(x):
        return left + (math.log10(x) - x0) / (x1 - x0) * (width - left - right)

    def py(y):
        return height - bottom - (math.log10(y) - y0) / (y1 - y0) * (height - top - bottom)

    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" '
           f'font-family="sans-serif" font-size="13">',
           f'<rect width="{width}" height="{height}" fill="white"/>',
           f'<text x="{width / 2}" y="28" text-anchor="middle" font-size="17">Relative RMS error of H '
           f'against time per vertex, one thread, {meshes} meshes, all tools in one run</text>']
    for e in range(x0, x1 + 1):
        x = px(10.0 ** e)
        out.append(f'<line x1="{x:.1f}" y1="{top}" x2="{x:.1f}" y2="{height - bottom}" stroke="#ddd"/>')
        out.append(f'<text x="{x:.1f}" y="{height - bottom + 18}" text-anchor="middle">1e{e} µs</text>')
    for e in range(y0, y1 + 1):
        y = py(10.0 ** e)
        out.append(f'<line x1="{left}" y1="{y:.1f}" x2="{width - right}" y2="{y:.1f}" stroke="#ddd"/>')
        out.append(f'<text x="{left - 8}" y="{y + 4:.1f}" text-anchor="end">1e{e}</text>')
    out.append(f'<text x="{(left + width - right) / 2}" y="{height - 18}" text-anchor="middle">'
               'µs per vertex (xtoon: weld + curvature; peers: the curvature call)</text>')
    for tool, x, y in points:
        if x > 0 and y > 0:
            out.append(f'<circle cx="{px(x):.1f}" cy="{py(y):.1f}" r="4" fill="{COLORS[tool]}" '
                       'fill-opacity="0.7"/>')
    tools = list(dict.fromkeys(p[0] for p in points))
    for i, tool in enumerate(tools):
        y = top + 20 + 22 * i
        out.append(f'<circle cx="{width - right + 20}" cy="{y}" r="5" fill="{COLORS[tool]}"/>')
        out.append(f'<text x="{width - right + 32}" y="{y + 4}">{LABELS[tool]}</text>')
    out.append("</svg>")
    with open(path, "w") as f:
        f.write("\n".join(out) + "\n")


if __name__ == "__main__":
    main()
