#!/usr/bin/env python3
"""Relative RMS error of H on the accuracy families, xtoon's estimators and the peers on
the same meshes in the same run.

    accuracy.py --xtoon PATH/TO/xtoon --meshes DIR [--peers meshlab,igl]

DIR holds NAME.obj and NAME.mean.npy pairs (the exact H per vertex): those of
`XTOON_FAMILIES_OUT=DIR cargo test --release -p xtoon_geometry --test curvature_families
-- --ignored write_family_meshes` (add XTOON_FAMILIES_LARGE=1 for the 524k and 2M tori) or
of make_meshes.py. For each mesh: `xtoon analyze --method default|rusinkiewicz|meyer`, then
pymeshlab's discrete mean curvature (the cotangent formula) and libigl's principal_curvature
(a quadric fit), as peer.py runs them. Prints a Markdown table; the last column is the
default's error over the best of libigl, MeshLab and raw Rusinkiewicz.
"""

import argparse
import glob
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
    args = parser.parse_args()
    peers = [p for p in args.peers.split(",") if p]
    work = tempfile.mkdtemp(prefix="xtoon-accuracy-")
    names = sorted(os.path.basename(p)[:-4] for p in glob.glob(os.path.join(args.meshes, "*.obj")))
    print("| mesh | vertices | " + " | ".join(f"xtoon {m}" for m in METHODS)
          + "".join(f" | {p}" for p in peers) + " | default / best of igl, MeshLab, raw |")
    print("|---|---:|" + "---:|" * (len(METHODS) + len(peers) + 1))
    for name in names:
        mesh = os.path.join(args.meshes, name + ".obj")
        exact = np.load(os.path.join(args.meshes, name + ".mean.npy"))
        errors = {}
        for method in METHODS:
            csv = os.path.join(work, "out.csv")
            subprocess.run([args.xtoon, "analyze", mesh, "-o", csv, "--method", method],
                           check=True, capture_output=True)
            errors[method] = relative_rms(np.loadtxt(csv, delimiter=",", skiprows=1, usecols=2), exact)
        for peer in peers:
            npy = os.path.join(work, peer + ".npy")
            subprocess.run([sys.executable, os.path.join(HERE, "peer.py"), peer, mesh, "--mean-out", npy],
                           check=True, capture_output=True,
                           env=dict(os.environ, OMP_NUM_THREADS="1", IGL_NUM_THREADS="1"))
            errors[peer] = relative_rms(np.load(npy), exact)
        best = min(errors[k] for k in ["rusinkiewicz"] + peers)
        cells = " | ".join(f"{100 * errors[k]:.4f} %" for k in METHODS + peers)
        print(f"| {name} | {len(exact):,} | {cells} | {errors['default'] / best:.2f} |", flush=True)


if __name__ == "__main__":
    main()
