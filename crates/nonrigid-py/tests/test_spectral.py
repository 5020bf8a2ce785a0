"""laplacian, eigs and the signatures, against scipy on the same operator."""

import os
import signal
import threading
import time

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as sla

import nonrigid
from conftest import torus


def test_laplacian_is_symmetric_psd_with_zero_row_sums(small_torus):
    v, f = small_torus
    L, M = nonrigid.laplacian(v, f)
    assert isinstance(L, sp.csr_matrix) and isinstance(M, sp.csr_matrix)
    assert L.shape == (len(v), len(v))
    assert abs(L - L.T).max() < 1e-14
    np.testing.assert_allclose(np.asarray(L.sum(axis=1)).ravel(), 0, atol=1e-12)
    x = np.random.default_rng(0).standard_normal(len(v))
    assert x @ (L @ x) > 0
    # Lumped mass: a diagonal summing to the surface area.
    assert (M - sp.diags(M.diagonal())).nnz == 0
    assert M.diagonal().sum() == pytest.approx(nonrigid.Mesh(v, f).area, rel=1e-12)


def test_laplacian_of_a_mesh_equals_that_of_its_arrays(small_torus):
    v, f = small_torus
    L1, M1 = nonrigid.laplacian(nonrigid.Mesh(v, f))
    L2, M2 = nonrigid.laplacian(np.asfortranarray(v.astype(">f8")), f.astype(np.int32))
    assert abs(L1 - L2).max() == 0 and abs(M1 - M2).max() == 0
    Li, _ = nonrigid.laplacian(v, f, kind="intrinsic_delaunay")
    assert Li.shape == L1.shape
    with pytest.raises(ValueError, match="kind"):
        nonrigid.laplacian(v, f, kind="graph")


def test_eigenvalues_equal_scipy_eigsh_on_the_same_operator():
    v, f = torus(nu=40, nv=16, seed=3)
    k = 30
    L, M = nonrigid.laplacian(v, f)
    evals, evecs = nonrigid.eigs(v, f, k)
    ref = np.sort(sla.eigsh(L.tocsc(), k=k, M=M.tocsc(), sigma=-1e-3, which="LM", tol=1e-14)[0])
    scale = ref[-1]
    assert abs(evals[0]) < 1e-9 * scale and abs(ref[0]) < 1e-9 * scale
    np.testing.assert_allclose(evals[1:], ref[1:], rtol=1e-8, atol=0)
    # M-orthonormal, not Euclidean-orthonormal; each vector solves the problem.
    assert evecs.shape == (len(v), k) and evecs.flags.f_contiguous
    np.testing.assert_allclose(evecs.T @ (M @ evecs), np.eye(k), atol=1e-8)
    assert np.linalg.norm(evecs[:, 1]) > 1.5
    r = L @ evecs - (M @ evecs) * evals
    assert np.abs(r).max() < 1e-6 * scale * np.abs(M @ evecs).max()


def test_eigs_forms_and_options_agree(small_torus):
    v, f = small_torus
    mesh = nonrigid.Mesh(v, f)
    a = nonrigid.eigs(v, f, 12)
    b = nonrigid.eigs(mesh, 12)
    c = nonrigid.eigs(mesh, k=12, laplacian="robust")
    # The same problem; the parallel dense and sparse kernels may round differently.
    _, M = nonrigid.laplacian(mesh)
    for x in (b, c):
        np.testing.assert_allclose(a[0], x[0], rtol=1e-11, atol=1e-12)
        np.testing.assert_allclose(a[1].T @ (M @ x[1]), np.eye(12), atol=1e-6)
    evals, evecs, info = nonrigid.eigs(mesh, k=12, return_info=True)
    assert info["max_residual"] <= 1e-8 and len(info["residuals"]) == 12
    with pytest.raises(ValueError, match="k must be"):
        nonrigid.eigs(mesh, k=0)
    with pytest.raises(ValueError, match="sigma"):
        nonrigid.eigs(mesh, k=5, sigma=1.0)
    with pytest.raises(ValueError, match="expected a Mesh, or"):
        nonrigid.eigs(v)


def test_hks_matches_its_closed_form_and_accepts_any_order(small_torus):
    v, f = small_torus
    evals, evecs = nonrigid.eigs(v, f, 20)
    times = np.array([0.01, 0.1, 1.0])
    h = nonrigid.hks(evals, evecs, times=times)
    expected = (evecs**2) @ np.exp(-np.outer(np.maximum(evals, 0), times))
    np.testing.assert_allclose(h, expected, rtol=1e-12)
    h_c = nonrigid.hks(evals.astype(np.float64), np.ascontiguousarray(evecs), times=times)
    np.testing.assert_array_equal(h, h_c)
    assert nonrigid.hks(evals, evecs).shape == (len(v), 100)


def test_sihks_and_wks_shapes_and_invariances(small_torus):
    v, f = small_torus
    mesh = nonrigid.Mesh(v, f)
    evals, evecs = nonrigid.eigs(mesh, k=30)
    s = nonrigid.sihks(evals, evecs)
    assert s.shape == (len(v), 6) and np.isfinite(s).all()
    w = nonrigid.wks(evals, evecs, mesh.area)
    assert w.shape == (len(v), 100) and (w >= 0).all()
    # WKS is scale invariant: scaling the mesh by 2 leaves it unchanged.
    big = nonrigid.Mesh(2 * v, f)
    e2, p2 = nonrigid.eigs(big, k=30)
    np.testing.assert_allclose(nonrigid.wks(e2, p2, big.area), w, rtol=1e-6, atol=1e-9)
    with pytest.raises(ValueError, match="ascending"):
        nonrigid.hks(evals[::-1], evecs)
    with pytest.raises(ValueError, match="columns"):
        nonrigid.hks(evals, evecs[:, :5])


# Last in this file: the interrupted solve finishes on its own thread in the background.
def test_ctrl_c_interrupts_a_long_call():
    v, f = torus(nu=240, nv=100, seed=9)
    # Ctrl-C every 0.2 s from 0.3 s on, until the call ends: one lost or early signal cannot make
    # the test pass or fail by chance. The handler raises once and ignores the rest, so no
    # KeyboardInterrupt escapes the test.
    raised = []

    def once(signum, frame):
        if not raised:
            raised.append(signum)
            raise KeyboardInterrupt

    done = threading.Event()

    def press():
        if done.wait(0.3):
            return
        while not done.is_set():
            os.kill(os.getpid(), signal.SIGINT)
            done.wait(0.2)

    previous = signal.signal(signal.SIGINT, once)
    sender = threading.Thread(target=press)
    start = time.perf_counter()
    sender.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            nonrigid.eigs(v, f, 300)
        elapsed = time.perf_counter() - start
    finally:
        done.set()
        sender.join()
        time.sleep(0.05)  # signals still pending reach `once` (and are ignored) here
        signal.signal(signal.SIGINT, previous)
    assert elapsed < 3.0
