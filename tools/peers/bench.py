#!/usr/bin/env python3
"""Side-by-side curvature benchmark: `xtoon analyze` against pymeshlab and libigl, each run
as one cold process per measurement, interleaved in the same run (each round runs every
tool once, in an order that rotates from round to round), medians over the rounds.

    bench.py --xtoon PATH/TO/xtoon --meshes DIR [--rounds 5] [--names a,b,c]
             [--peers meshlab,igl] [--out results.json]

DIR holds the meshes of make_meshes.py (NAME.obj and NAME.mean.npy); by default
torus524k, torus524k_shuffled and torus2m. Per mesh and tool:

- xtoon, 1 and 2 threads (RAYON_NUM_THREADS): `xtoon analyze MESH -o CSV --timings`; the
  time that counts is weld + curvature from its JSON line (load and CSV writing aside);
- meshlab (pymeshlab's discrete mean curvature) and igl (libigl's principal_curvature),
  one thread (OMP_NUM_THREADS=1, IGL_NUM_THREADS=1): the curvature call alone, timed inside
  the process (loading aside).

Every run goes through `/usr/bin/time -v`, whose peak resident set size is reported too.
After the timed rounds, one more run of each tool writes its mean curvature, scored against
the exact H (relative RMS error). Prints Markdown tables; --out also saves every sample.
A developer tool: it needs tools/peers/setup.sh's virtual environment, and .ci/run does not
use it.
"""

import argparse
import datetime
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))


def timed(cmd, env_extra):
    env = dict(os.environ)
    env.update(env_extra)
    proc = subprocess.run(
        ["/usr/bin/time", "-v"] + cmd, env=env, capture_output=True, text=True
    )
    if proc.returncode != 0:
        sys.exit(f"failed: {' '.join(cmd)}\n{proc.stderr[-3000:]}")
    rss_kb = int(re.search(r"Maximum resident set size \(kbytes\): (\d+)", proc.stderr).group(1))
    wall = re.search(r"Elapsed \(wall clock\) time \(h:mm:ss or m:ss\): ([\d:.]+)", proc.stderr).group(1)
    seconds = 0.0
    for part in wall.split(":"):
        seconds = seconds * 60 + float(part)
    line = [l for l in proc.stdout.splitlines() if l.startswith("{")][-1]
    return json.loads(line), rss_kb * 1024, seconds


def tools(args, csv_path):
    out = []
    for threads in (1, 2):
        out.append((
            f"xtoon {threads}t",
            lambda mesh, t=threads: [args.xtoon, "analyze", mesh, "-o", csv_path, "--timings"],
            {"RAYON_NUM_THREADS": str(threads)},
        ))
    one = {"OMP_NUM_THREADS": "1", "IGL_NUM_THREADS": "1"}
    python = sys.executable
    for peer in args.peers:
        out.append((
            f"{peer} 1t",
            lambda mesh, p=peer: [python, os.path.join(HERE, "peer.py"), p, mesh],
            one,
        ))
    return out


def stage_seconds(name, report):
    s = report["seconds"]
    if name.startswith("xtoon"):
        return {
            "load": s["load"],
            "weld": s["weld"],
            "curvature": s["curvature"],
            "counted": s["weld"] + s["curvature"],
        }
    return {"load": s["load"], "counted": s["curvature"]}


def relative_rms(estimate, exact):
    return float(np.sqrt(np.sum((estimate - exact) ** 2) / np.sum(exact ** 2)))


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--xtoon", required=True)
    parser.add_argument("--meshes", required=True)
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--names", default="torus524k,torus524k_shuffled,torus2m")
    parser.add_argument("--peers", default="meshlab,igl")
    parser.add_argument("--peer-rounds", type=int, default=None,
                        help="rounds for the peers on meshes over 1M vertices (default: --rounds)")
    parser.add_argument("--out")
    args = parser.parse_args()
    args.peers = [p for p in args.peers.split(",") if p]
    names = args.names.split(",")
    work = tempfile.mkdtemp(prefix="xtoon-bench-")
    csv_path = os.path.join(work, "out.csv")
    runners = tools(args, csv_path)
    samples = {}
    for name in names:
        mesh = os.path.join(args.meshes, name + ".obj")
        for r in range(args.rounds):
            shift = r % len(runners)
            for label, cmd, env in runners[shift:] + runners[:shift]:
                big = name.endswith("2m")
                if (not label.startswith("xtoon") and big and args.peer_rounds is not None
                        and r >= args.peer_rounds):
                    continue
                report, rss, wall = timed(cmd(mesh), env)
                entry = stage_seconds(label, report)
                entry.update({"rss": rss, "wall": wall, "vertices": report["vertices"]})
                samples.setdefault(name, {}).setdefault(label, []).append(entry)
                print(f"{name} round {r + 1} {label}: counted {entry['counted']:.3f} s, "
                      f"wall {wall:.2f} s, peak {rss / 2**20:.0f} MiB", file=sys.stderr)
    # Accuracy: one more run each, writing the mean curvature.
    accuracy = {}
    for name in names:
        mesh = os.path.join(args.meshes, name + ".obj")
        exact = np.load(os.path.join(args.meshes, name + ".mean.npy"))
        got = {}
        timed([args.xtoon, "analyze", mesh, "-o", csv_path, "--timings"], {})
        got["xtoon"] = np.loadtxt(csv_path, delimiter=",", skiprows=1, usecols=2)
        for peer in args.peers:
            npy = os.path.join(work, peer + ".npy")
            timed([sys.executable, os.path.join(HERE, "peer.py"), peer, mesh, "--mean-out", npy],
                  {"OMP_NUM_THREADS": "1", "IGL_NUM_THREADS": "1"})
            got[peer] = np.load(npy)
        accuracy[name] = {tool: relative_rms(values, exact) for tool, values in got.items()}

    commit = subprocess.run(["git", "-C", HERE, "rev-parse", "--short", "HEAD"],
                            capture_output=True, text=True).stdout.strip()
    dirty = subprocess.run(["git", "-C", HERE, "status", "--porcelain", "--untracked-files=no"],
                           capture_output=True, text=True).stdout.strip()
    print(f"\n{datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M} UTC, commit {commit}"
          f"{' (with uncommitted changes)' if dirty else ''}, {os.cpu_count()} CPUs, "
          f"{args.rounds} interleaved rounds, medians.\n")
    for name in names:
        per = samples[name]
        n = per["xtoon 1t"][0]["vertices"]
        print(f"### {name} ({n:,} vertices)\n")
        print("| tool | counted (s) | load (s) | weld (s) | curvature (s) | process wall (s) | peak RSS (MiB) | bytes / vertex | rounds |")
        print("|---|---:|---:|---:|---:|---:|---:|---:|---:|")
        med = {}
        for label, runs in per.items():
            m = {k: statistics.median(run[k] for run in runs) for k in runs[0] if k != "vertices"}
            med[label] = m
            weld = f"{m['weld']:.3f}" if "weld" in m else ""
            curv = f"{m['curvature']:.3f}" if "curvature" in m else ""
            print(f"| {label} | {m['counted']:.3f} | {m['load']:.3f} | {weld} | {curv} | "
                  f"{m['wall']:.2f} | {m['rss'] / 2**20:.0f} | {m['rss'] / n:.0f} | {len(runs)} |")
        print()
        if "meshlab 1t" in med:
            print(f"- pymeshlab curvature call / xtoon weld + curvature, 1 thread: "
                  f"{med['meshlab 1t']['counted'] / med['xtoon 1t']['counted']:.2f}x")
        if "igl 1t" in med:
            print(f"- libigl principal_curvature call / xtoon weld + curvature, 1 thread: "
                  f"{med['igl 1t']['counted'] / med['xtoon 1t']['counted']:.2f}x")
        print(f"- xtoon 1 thread / 2 threads: {med['xtoon 1t']['counted'] / med['xtoon 2t']['counted']:.2f}x")
        if name.endswith("_shuffled") and name[: -len("_shuffled")] in samples:
            base = {label: statistics.median(run["counted"] for run in runs)
                    for label, runs in samples[name[: -len("_shuffled")]].items()}
            for label in ("xtoon 1t", "xtoon 2t") + tuple(f"{p} 1t" for p in args.peers):
                if label in base:
                    print(f"- {label} shuffled / unshuffled: {med[label]['counted'] / base[label]:.2f}x")
        acc = ", ".join(f"{tool} {100 * e:.3f} %" for tool, e in accuracy[name].items())
        print(f"- relative RMS error of H: {acc}\n")
    if args.out:
        with open(args.out, "w") as f:
            json.dump({"commit": commit, "samples": samples, "accuracy": accuracy}, f, indent=1)


if __name__ == "__main__":
    main()
