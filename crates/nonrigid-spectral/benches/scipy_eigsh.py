"""Baseline for examples/bench_eigen.rs: scipy's eigsh(L, k, M=M, sigma=-0.01) on the same L, M.

Usage: python3 scipy_eigsh.py DIR [k ...]   (DIR written by bench_eigen --out DIR)
Prints both times, the ratio, and the largest relative eigenvalue difference (must be <= 1e-6).
"""
import sys
import time

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import eigsh


def load_pencil(d):
    """L (CSC) and the lumped mass diagonal as bench_eigen wrote them under `d`."""
    rows = np.fromfile(f"{d}/rows.i64", dtype="<i8")
    cols = np.fromfile(f"{d}/cols.i64", dtype="<i8")
    vals = np.fromfile(f"{d}/vals.f64", dtype="<f8")
    mass = np.fromfile(f"{d}/mass.f64", dtype="<f8")
    n = mass.size
    return sp.csc_matrix((vals, (rows, cols)), shape=(n, n)), mass


def main():
    d = sys.argv[1]
    ks = [int(x) for x in sys.argv[2:]] or [100, 300]
    L, mass = load_pencil(d)
    n = mass.size
    M = sp.diags(mass).tocsc()
    print(f"n = {n}, nnz(L) = {L.nnz}")
    print(f"{'k':>5} {'scipy s':>9} {'rust s':>9} {'ratio':>7} {'max rel diff':>13}")
    for k in ks:
        t = time.perf_counter()
        w = eigsh(L, k=k, M=M, sigma=-0.01, which="LM", return_eigenvectors=True)[0]
        ts = time.perf_counter() - t
        w = np.sort(w)
        ours = np.fromfile(f"{d}/evals_{k}.f64", dtype="<f8")
        tr = float(open(f"{d}/time_{k}.txt").read())
        scale = np.maximum(np.abs(w), 1e-8 * np.abs(w).max())
        diff = np.max(np.abs(ours - w) / scale)
        ok = "ok" if diff <= 1e-6 else "MISMATCH"
        print(f"{k:>5} {ts:>9.3f} {tr:>9.3f} {ts / tr:>7.2f} {diff:>13.2e} {ok}")


if __name__ == "__main__":
    main()
