"""Measures two eigensolver strategies of issue #26 with scipy, on the L, M that
examples/bench_eigen.rs writes (`--out DIR`), against scipy's plain shift-invert `eigsh`:

* LOBPCG preconditioned by the exact factor of L - sigma M (scipy's `lobpcg`, block k + 16,
  sigma = -lambda_k / 20 as our solver uses), to the residual our solver accepts;
* spectrum slicing: the k pairs as two slices of k / 2, each a shift-invert `eigsh` of its own
  factorisation (the second shifted to the middle of its slice), timed one after the other.

Usage: python3 candidates.py DIR K
Prints each strategy's time, its ratio to plain `eigsh` and the largest relative eigenvalue
difference to our solver's values (`evals_K.f64`).
"""
import sys
import time
import warnings

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import LinearOperator, eigsh, lobpcg, splu

from scipy_eigsh import load_pencil

d, k = sys.argv[1], int(sys.argv[2])
L, mass = load_pencil(d)
ours = np.fromfile(f"{d}/evals_{k}.f64", dtype="<f8")
n = mass.size
M = sp.diags(mass).tocsc()
l1 = abs(L).sum(axis=0).max()


def rel_diff(w):
    w = np.sort(w)[:k]
    scale = np.maximum(np.abs(ours), 1e-8 * np.abs(ours).max())
    return np.max(np.abs(w - ours) / scale)


def residual(w, x):
    """Our solver's relative residual (`eigen::relative_residuals`), largest over the pairs."""
    lx, mx = L @ x, M @ x
    r = np.linalg.norm(lx - mx * w, axis=0)
    den = (np.linalg.norm(lx, axis=0) + np.abs(w) * np.linalg.norm(mx, axis=0)
           + 1e-6 * l1 * np.linalg.norm(x, axis=0))
    return np.max(r / den)


t = time.perf_counter()
w0 = eigsh(L, k=k, M=M, sigma=-0.01, which="LM")[0]
t_plain = time.perf_counter() - t
print(f"n = {n}, k = {k}: plain eigsh {t_plain:.3f} s, max rel diff {rel_diff(w0):.1e}")

# Spectrum slicing: lowest k/2, then the k/2 nearest the middle of the upper slice.
h = k // 2
t = time.perf_counter()
w_lo = eigsh(L, k=h, M=M, sigma=-0.01, which="LM")[0]
t_lo = time.perf_counter() - t
mid = 0.5 * (ours[h] + ours[k - 1])
t = time.perf_counter()
w_hi = eigsh(L, k=k - h, M=M, sigma=mid, which="LM")[0]
t_hi = time.perf_counter() - t
w_sl = np.concatenate([w_lo, w_hi])
print(
    f"slicing 2 x {h}: {t_lo:.3f} + {t_hi:.3f} = {t_lo + t_hi:.3f} s "
    f"(ratio to plain {t_plain / (t_lo + t_hi):.2f}; in parallel at best "
    f"{t_plain / max(t_lo, t_hi):.2f}), max rel diff {rel_diff(w_sl):.1e}"
)

# LOBPCG with the exact factor as preconditioner.
sigma = -ours[k - 1] / 20.0
rng = np.random.default_rng(0)
t = time.perf_counter()
lu = splu((L - sigma * M).tocsc())
prec = LinearOperator((n, n), matvec=lu.solve, matmat=lu.solve, dtype=float)
x0 = rng.standard_normal((n, k + 16))
with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    w, x, hist = lobpcg(
        L, x0, B=M, M=prec, tol=1e-8 * l1, maxiter=200, largest=False,
        retResidualNormsHistory=True,
    )
t_lob = time.perf_counter() - t
order = np.argsort(w)[:k]
print(
    f"lobpcg block {k + 16}: {t_lob:.3f} s, {len(hist)} iterations "
    f"(ratio to plain {t_plain / t_lob:.2f}), max rel diff {rel_diff(w[order]):.1e}, "
    f"largest relative residual {residual(w[order], x[:, order]):.1e}"
)
