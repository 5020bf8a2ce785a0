#!/usr/bin/env python3
"""Our eigensolver against scipy's eigsh in the same run, on the same cotangent operator.

Runs the example `bench_eigen` of nonrigid-spectral (which builds the operator, times our solver
and writes L, M and our eigenvalues as raw little-endian files), then scipy's
`eigsh(L, k, M=M, sigma=-0.01, which="LM")` on exactly those matrices, and prints both times, the
ratio, the largest relative eigenvalue difference and the machine's load average before and after
(ratios measured while other work runs are not comparable: scipy's threaded BLAS loses far more to
a busy machine than our solver does).

Usage (from the repository root):
    python3 ci/bench_spectrum_scipy.py [--mesh FILE | --n 10000] [--k 100,300] [--bin PATH]

Without scipy (or numpy) it prints a message and exits 0. `--bin` names an already built
`bench_eigen` binary; by default the script runs `cargo run --release -p nonrigid-spectral
--example bench_eigen`.
"""
import argparse
import os
import subprocess
import sys
import tempfile
import time


def load():
    try:
        return "load average %.2f %.2f %.2f (%d CPUs)" % (*os.getloadavg(), os.cpu_count() or 0)
    except OSError:
        return "load average unavailable"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mesh", help="mesh file (default: the benchmark's irregular torus)")
    ap.add_argument("--n", type=int, default=10000, help="torus vertices when no --mesh")
    ap.add_argument("--k", default="100,300", help="comma-separated pair counts")
    ap.add_argument("--bin", help="prebuilt bench_eigen binary")
    ap.add_argument("--sigma", type=float, default=-0.01, help="scipy's shift (default -0.01)")
    args = ap.parse_args()
    try:
        import numpy as np
        import scipy
        import scipy.sparse as sp
        from scipy.sparse.linalg import eigsh
    except ImportError as e:
        print(f"skipped: scipy/numpy not available ({e}); pip install -r ci/requirements-test.txt")
        return 0
    ks = [int(x) for x in args.k.split(",")]
    with tempfile.TemporaryDirectory(prefix="nonrigid-bench-") as d:
        cmd = [args.bin] if args.bin else [
            "cargo", "run", "--quiet", "--release", "-p", "nonrigid-spectral",
            "--example", "bench_eigen", "--"]
        cmd += ["--k", ",".join(map(str, ks)), "--out", d]
        cmd += ["--mesh", args.mesh] if args.mesh else ["--n", str(args.n)]
        print("before:", load())
        print("running:", " ".join(cmd), flush=True)
        subprocess.run(cmd, check=True)
        rows = np.fromfile(f"{d}/rows.i64", dtype="<i8")
        cols = np.fromfile(f"{d}/cols.i64", dtype="<i8")
        vals = np.fromfile(f"{d}/vals.f64", dtype="<f8")
        mass = np.fromfile(f"{d}/mass.f64", dtype="<f8")
        n = mass.size
        L = sp.csc_matrix((vals, (rows, cols)), shape=(n, n))
        M = sp.diags(mass).tocsc()
        print(f"operator: n = {n}, nnz(L) = {L.nnz}; numpy {np.__version__}, scipy {scipy.__version__}")
        print(f"{'k':>5} {'scipy s':>9} {'ours s':>9} {'ratio':>7} {'max rel diff':>13}")
        worst = 0.0
        for k in ks:
            t = time.perf_counter()
            w = eigsh(L, k=k, M=M, sigma=args.sigma, which="LM", return_eigenvectors=True)[0]
            ts = time.perf_counter() - t
            w = np.sort(w)
            ours = np.fromfile(f"{d}/evals_{k}.f64", dtype="<f8")
            tr = float(open(f"{d}/time_{k}.txt").read())
            scale = np.maximum(np.abs(w), 1e-8 * np.abs(w).max())
            diff = float(np.max(np.abs(ours - w) / scale))
            worst = max(worst, diff)
            print(f"{k:>5} {ts:>9.3f} {tr:>9.3f} {ts / tr:>7.2f} {diff:>13.2e}", flush=True)
        print("after:", load())
    if worst > 1e-6:
        print(f"eigenvalues disagree: {worst:.2e} > 1e-6")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
