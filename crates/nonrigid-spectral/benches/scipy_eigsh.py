"""The scipy reference for our eigensolver: eigsh(L, k, M=M, sigma=-0.01) on the same L, M.

Usage:
  python3 scipy_eigsh.py DIR [k ...]
      DIR written by `examples/bench_eigen --out DIR`: prints both times (ours from DIR), the
      ratio, and the largest relative eigenvalue difference (must be <= 1e-6).
  python3 scipy_eigsh.py DIR k --json [--repeat R]
      For `nonrigid bench spectrum`: solves for k pairs R times (the fastest counts) and prints
      one JSON object: k, seconds, the eigenvalues and scipy's version.
"""
import json
import sys
import time

import numpy as np
import scipy
import scipy.sparse as sp
from scipy.sparse.linalg import eigsh


def load_pencil(d):
    """L (CSC) and the lumped mass diagonal as written under `d`."""
    rows = np.fromfile(f"{d}/rows.i64", dtype="<i8")
    cols = np.fromfile(f"{d}/cols.i64", dtype="<i8")
    vals = np.fromfile(f"{d}/vals.f64", dtype="<f8")
    mass = np.fromfile(f"{d}/mass.f64", dtype="<f8")
    n = mass.size
    return sp.csc_matrix((vals, (rows, cols)), shape=(n, n)), mass


def solve(L, M, k):
    """The k smallest eigenvalues (sorted) and the wall time of the eigsh call alone."""
    t = time.perf_counter()
    w = eigsh(L, k=k, M=M, sigma=-0.01, which="LM", return_eigenvectors=True)[0]
    return np.sort(w), time.perf_counter() - t


def warm_up():
    """One small shift-invert solve first, so that the timed calls of a fresh process do not pay
    for loading SuperLU, ARPACK and the BLAS threads (`nonrigid bench spectrum` starts a process
    per round)."""
    n = 400
    lap = sp.diags([-np.ones(n - 1), 2.0 * np.ones(n), -np.ones(n - 1)], [-1, 0, 1]).tocsc()
    eigsh(lap, k=6, M=sp.identity(n, format="csc"), sigma=-0.01, which="LM")


def main():
    args = sys.argv[1:]
    as_json = "--json" in args
    repeat = 1
    if "--repeat" in args:
        i = args.index("--repeat")
        repeat = max(1, int(args[i + 1]))
        del args[i : i + 2]
    args = [a for a in args if a != "--json"]
    d = args[0]
    ks = [int(x) for x in args[1:]] or [100, 300]
    L, mass = load_pencil(d)
    n = mass.size
    M = sp.diags(mass).tocsc()
    if as_json:
        warm_up()
        for k in ks:
            runs = [solve(L, M, k) for _ in range(repeat)]
            w, ts = min(runs, key=lambda r: r[1])
            out = {"k": k, "seconds": ts, "eigenvalues": w.tolist(), "scipy": scipy.__version__}
            print(json.dumps(out))
        return
    print(f"n = {n}, nnz(L) = {L.nnz}")
    print(f"{'k':>5} {'scipy s':>9} {'rust s':>9} {'ratio':>7} {'max rel diff':>13}")
    for k in ks:
        w, ts = solve(L, M, k)
        ours = np.fromfile(f"{d}/evals_{k}.f64", dtype="<f8")
        tr = float(open(f"{d}/time_{k}.txt").read())
        # As `nonrigid bench spectrum`: relative to the larger of the two, except null
        # eigenvalues (both within 1e-9 of the top, zero to round-off), relative to the top.
        top = np.abs(w).max()
        big = np.maximum(np.abs(ours), np.abs(w))
        scale = np.where(big <= 1e-9 * top, top, big)
        diff = np.max(np.abs(ours - w) / np.maximum(scale, np.finfo(float).tiny))
        ok = "ok" if diff <= 1e-6 else "MISMATCH"
        print(f"{k:>5} {ts:>9.3f} {tr:>9.3f} {ts / tr:>7.2f} {diff:>13.2e} {ok}")


if __name__ == "__main__":
    main()
