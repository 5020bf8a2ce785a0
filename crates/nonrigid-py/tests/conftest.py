"""Shared fixtures: small meshes made with numpy, and the `nonrigid` binary for the CLI checks."""

import os
import pathlib
import shutil

import numpy as np
import pytest

REPO = pathlib.Path(__file__).resolve().parents[3]


def torus(nu=24, nv=12, R=1.0, r=0.4, wobble=0.05, seed=0):
    """A closed torus grid (genus 1), with a seeded radial wobble so its spectrum has no exact
    multiplicities; vertices float64, faces int64 (counter-clockwise from outside)."""
    rng = np.random.default_rng(seed)
    u = np.arange(nu) * 2 * np.pi / nu
    w = np.arange(nv) * 2 * np.pi / nv
    uu, ww = np.meshgrid(u, w, indexing="ij")
    rr = r * (1 + wobble * rng.standard_normal(uu.shape))
    x = (R + rr * np.cos(ww)) * np.cos(uu)
    y = (R + rr * np.cos(ww)) * np.sin(uu)
    z = rr * np.sin(ww)
    v = np.stack([x, y, z], axis=-1).reshape(-1, 3)
    idx = lambda i, j: (i % nu) * nv + (j % nv)  # noqa: E731
    faces = []
    for i in range(nu):
        for j in range(nv):
            a, b, c, d = idx(i, j), idx(i + 1, j), idx(i + 1, j + 1), idx(i, j + 1)
            faces.append((a, b, c))
            faces.append((a, c, d))
    return v, np.asarray(faces, dtype=np.int64)


@pytest.fixture
def small_torus():
    return torus()


def cli_binary():
    """The `nonrigid` binary `cargo test --workspace` built (or $NONRIGID_CLI); None if absent
    outside CI, a failure in CI."""
    env = os.environ.get("NONRIGID_CLI")
    candidates = [env] if env else []
    candidates += [str(REPO / "target" / p / "nonrigid") for p in ("debug", "release")]
    candidates.append(shutil.which("nonrigid"))
    for c in candidates:
        if c and os.path.isfile(c) and os.access(c, os.X_OK):
            return c
    if os.environ.get("CI") == "true":
        pytest.fail("the nonrigid binary is missing (cargo build -p nonrigid-cli, or set NONRIGID_CLI)")
    pytest.skip("the nonrigid binary is not built (cargo build -p nonrigid-cli)")
