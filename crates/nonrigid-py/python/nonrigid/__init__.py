"""nonrigid: non-rigid 3D shape retrieval (SHREC'15) from Python, numpy in and out.

>>> import nonrigid
>>> mesh = nonrigid.load("shape.off")                 # vertices float64 n x 3, faces int64 m x 3
>>> L, M = nonrigid.laplacian(mesh)                   # scipy.sparse CSR, L phi = lambda M phi
>>> evals, evecs = nonrigid.eigs(mesh, k=100)         # evecs M-orthonormal: evecs.T @ M @ evecs = I
>>> sig = nonrigid.hks(evals, evecs)                  # n x 100 heat kernel signature
>>> d = nonrigid.describe("ShapeDNA", [mesh, other])  # one descriptor per mesh, any sizes
>>> D = nonrigid.dissimilarity("ShapeDNA", d)         # N x N
>>> nonrigid.evaluate(D, ["cat", "dog"])["micro"]     # NN, FT, ST, E, DCG as `nonrigid eval`

Every long call releases the GIL and honours Ctrl-C; ``Mesh`` and ``Index`` pickle.
"""

from __future__ import annotations

import os
from typing import Any, Hashable, List, Optional, Sequence, Tuple, Union

from . import _nonrigid
from ._errors import IndexFormatError, MeshError, MethodError, NonrigidError, SpectralError
from ._nonrigid import Index, Mesh, eigs, hks, load, runs, sihks, wks

__version__ = _nonrigid.__version__

__all__ = [
    "Descriptions",
    "Index",
    "IndexFormatError",
    "Mesh",
    "MeshError",
    "MethodError",
    "NonrigidError",
    "SpectralError",
    "describe",
    "dissimilarity",
    "eigs",
    "evaluate",
    "hks",
    "laplacian",
    "load",
    "runs",
    "sihks",
    "wks",
]


def _restore_mesh(vertices, faces, source=None):
    """Unpickles a Mesh (its arrays, and the file it was read from)."""
    return _nonrigid._mesh_with_source(vertices, faces, source)


def _restore_index(path):
    """Unpickles an Index by reopening its folder."""
    return Index.open(path)


def laplacian(vertices, faces=None, kind: str = "cotangent"):
    """The Laplace-Beltrami operator pair ``(L, M)`` of a mesh: ``L phi = lambda M phi``.

    ``laplacian(mesh)`` or ``laplacian(vertices, faces)``. ``L`` is the cotangent stiffness
    (symmetric, positive semi-definite, rows summing to zero), ``M`` the lumped barycentric mass
    (diagonal, positive). ``kind``: ``"cotangent"`` (default), ``"intrinsic_delaunay"`` (the
    intrinsic Delaunay cotangent operator, non-negative weights), or ``"robust"`` (the CLI's
    choice: cotangent unless a triangle makes it unsafe, then the mollified intrinsic Delaunay
    operator, with a warning). Returns ``scipy.sparse.csr_matrix`` objects; without scipy,
    ``((data, (row, col)), shape)`` COO triples for each, which ``scipy.sparse.coo_matrix``
    accepts. The mesh is used as given: no repair.
    """
    data, row, col, n, mass = _nonrigid._laplacian(vertices, faces, kind)
    try:
        import scipy.sparse as sp
    except ImportError:
        import numpy as np

        diag = np.arange(n, dtype=np.int64)
        return ((data, (row, col)), (n, n)), ((mass, (diag, diag)), (n, n))
    L = sp.csr_matrix((data, (row, col)), shape=(n, n))
    M = sp.diags(mass, format="csr")
    return L, M


class Descriptions(list):
    """The descriptors ``describe`` returns: a list of float32 arrays (one per mesh, lengths may
    differ between runs), with the run's name, the fitted model (bytes, for ``dissimilarity``)
    and the warnings about the meshes."""

    run: str
    model: bytes
    warnings: List[str]

    def __init__(self, items=(), run: str = "", model: bytes = b"", warnings=()):
        super().__init__(items)
        self.run = run
        self.model = model
        self.warnings = list(warnings)

    def __reduce__(self):
        return (Descriptions, (list(self), self.run, self.model, self.warnings))

    def __repr__(self):
        return f"Descriptions({self.run!r}, {len(self)} descriptors)"


MeshLike = Union[Mesh, Tuple[Any, Any]]


def describe(
    run: str,
    meshes: Union[MeshLike, Sequence[MeshLike]],
    *,
    seed: int = 0,
    cache: Optional[Union[str, os.PathLike]] = None,
    reference: Optional[Tuple[Sequence[MeshLike], Sequence[Hashable]]] = None,
    jobs: Optional[int] = None,
) -> Descriptions:
    """One descriptor per mesh for the SHREC'15 run ``run`` (see ``runs()``).

    ``meshes``: a list of ``Mesh`` objects or ``(vertices, faces)`` pairs, of any sizes (a
    single mesh is a list of one). A run with a database-level fit (codebook, PCA) fits it on
    these meshes, as the track does on its database; describing a new mesh against a fixed model
    is what ``Index`` is for. Each mesh is described whole on one thread, so it gets the same
    descriptor alone, in a batch or in a worker process. ``seed`` seeds every random step;
    ``cache`` is a folder for per-mesh results (eigenpairs, features); ``reference`` is
    ``(meshes, labels)`` of a labelled benchmark for runs that learn weights (Multi-Feature);
    ``jobs`` the number of threads (default: one per core).
    """
    ref_meshes, ref_labels = None, None
    if reference is not None:
        ref_meshes, labels = reference
        index = {}
        ref_labels = [index.setdefault(l, len(index)) for l in labels]
    descs, model, warnings = _nonrigid._describe(
        run,
        meshes,
        seed=seed,
        cache=None if cache is None else os.fspath(cache),
        reference=ref_meshes,
        labels=ref_labels,
        jobs=jobs,
    )
    return Descriptions(descs, run=run, model=bytes(model), warnings=warnings)


def dissimilarity(run: str, descriptors: Sequence[Any], *, model: Optional[bytes] = None):
    """The N x N float64 matrix of ``run``'s dissimilarity between ``descriptors``.

    Pass ``describe``'s result: it carries the model its run was fitted with, which some runs
    compare under. A plain list of arrays works for runs with nothing fitted.
    """
    if model is None:
        model = getattr(descriptors, "model", None) or None
    return _nonrigid._dissimilarity(run, list(descriptors), model)


def evaluate(
    matrix,
    labels: Union[str, os.PathLike, Sequence[Hashable]],
    *,
    names: Optional[Sequence[str]] = None,
) -> dict:
    """Scores an N x N dissimilarity matrix (rows are queries) exactly as ``nonrigid eval``.

    ``labels``: the class of each row (any hashable values; classes are ordered by first
    appearance), or the path of a PSB ``.cla`` file (rows then follow the SHREC convention,
    model ids ascending, as ``nonrigid eval`` reads matrices). Returns the run's entry of
    ``results.json``: ``micro`` and ``macro`` averages of NN, FT, ST, E, DCG (``nn``, ``ft``,
    ``st``, ``e``, ``dcg``), ``per_model`` and ``per_class`` results, the PR curves ``pr_micro``
    and ``pr_macro`` (precision at the recall levels in ``recall``; None where undefined),
    E ceilings and counts.
    """
    import json

    if isinstance(labels, (str, os.PathLike)):
        text = _nonrigid._evaluate(matrix, cla=os.fspath(labels))
    else:
        index: dict = {}
        class_of = [index.setdefault(l, len(index)) for l in labels]
        class_names = [str(c) for c in index]
        text = _nonrigid._evaluate(
            matrix,
            class_of=class_of,
            class_names=class_names,
            names=None if names is None else [str(n) for n in names],
        )
    return json.loads(text)
