"""Type stubs of nonrigid (the Rust extension and the package around it)."""

import os
from typing import Any, Dict, Hashable, List, Literal, Optional, Sequence, Tuple, Union, overload

import numpy as np
import numpy.typing as npt

__version__: str

_PathLike = Union[str, os.PathLike]
_Kind = Literal["cotangent", "intrinsic_delaunay", "robust"]

class NonrigidError(Exception):
    """Base class of every nonrigid-specific exception."""
    path: Optional[str]
    line: Optional[int]

class MeshError(NonrigidError, ValueError):
    """A malformed mesh file or an invalid mesh; ``path`` and ``line`` where known."""

class SpectralError(NonrigidError, RuntimeError):
    """The eigensolver failed."""

class MethodError(NonrigidError, RuntimeError):
    """A run's fit or describe failed for a reason other than a bad mesh."""

class IndexFormatError(NonrigidError, ValueError):
    """A folder that is not an index this version reads."""

class Mesh:
    """A triangle mesh as given or read: no repair. Immutable; pickles as its arrays."""

    def __init__(self, vertices: npt.ArrayLike, faces: npt.ArrayLike) -> None:
        """``vertices`` n x 3 of any real dtype, ``faces`` m x 3 of integers (or integral
        floats), 0-based; any memory order. Raises ``MeshError`` for an index out of range or a
        non-finite coordinate, ``ValueError`` for a wrong shape or dtype."""
    @property
    def vertices(self) -> npt.NDArray[np.float64]:
        """n x 3 float64 (a new array on each access)."""
    @property
    def faces(self) -> npt.NDArray[np.int64]:
        """m x 3 int64 (a new array on each access)."""
    @property
    def n_vertices(self) -> int: ...
    @property
    def n_faces(self) -> int: ...
    @property
    def area(self) -> float:
        """Total surface area."""
    @property
    def source(self) -> Optional[str]:
        """The file the mesh was read from, if any."""
    def content_hash(self) -> str:
        """blake3 content hash (the cache and index key)."""
    def info(self) -> Dict[str, Any]:
        """The ``nonrigid mesh info`` report: counts of defects, genus, ``watertight``."""
    def save(self, path: _PathLike) -> None:
        """Writes .off/.obj/.ply/.stl (optionally .gz) by extension."""
    def __eq__(self, other: object) -> bool: ...
    def __hash__(self) -> int: ...

def load(path: _PathLike) -> Mesh:
    """Reads .off/.obj/.ply/.stl (optionally gzipped) as it is. ``MeshError`` (with ``path``
    and ``line``) for a malformed file, ``FileNotFoundError``/``OSError`` when unreadable."""

@overload
def laplacian(vertices: Mesh, faces: None = ..., kind: _Kind = ...) -> Tuple[Any, Any]: ...
@overload
def laplacian(vertices: npt.ArrayLike, faces: npt.ArrayLike, kind: _Kind = ...) -> Tuple[Any, Any]: ...
def laplacian(vertices: Any, faces: Any = None, kind: _Kind = "cotangent") -> Tuple[Any, Any]:
    """``(L, M)`` as ``scipy.sparse.csr_matrix`` (``L phi = lambda M phi``; ``L`` positive
    semi-definite, ``M`` lumped diagonal mass). Without scipy: ``((data, (row, col)), shape)``
    for each."""

def eigs(
    vertices: Union[Mesh, npt.ArrayLike],
    faces: Optional[Union[npt.ArrayLike, int]] = None,
    k: Optional[int] = None,
    *,
    laplacian: _Kind = "cotangent",
    sigma: Optional[float] = None,
    tol: float = 1e-8,
    seed: int = 0,
    return_info: bool = False,
) -> Any:
    """The ``k`` (default 300) smallest eigenpairs of ``L phi = lambda M phi``:
    ``(evals (k,), evecs (n x k, Fortran order))``, evecs **M-orthonormal**
    (``evecs.T @ M @ evecs = I``). ``eigs(mesh, k)`` or ``eigs(vertices, faces, k)``.
    With ``return_info=True``, a third item: a dict of residuals, method, restarts, sigma and
    warnings. Releases the GIL; Ctrl-C interrupts."""

def hks(
    evals: npt.ArrayLike,
    evecs: npt.ArrayLike,
    *,
    times: Optional[npt.ArrayLike] = None,
    count: int = 100,
    area: Optional[float] = None,
) -> npt.NDArray[np.float64]:
    """Heat kernel signature, n x len(times)."""

def sihks(
    evals: npt.ArrayLike,
    evecs: npt.ArrayLike,
    *,
    times: Optional[npt.ArrayLike] = None,
    count: int = 100,
    frequencies: int = 6,
    area: Optional[float] = None,
) -> npt.NDArray[np.float64]:
    """Scale-invariant HKS, n x frequencies."""

def wks(
    evals: npt.ArrayLike,
    evecs: npt.ArrayLike,
    area: float,
    *,
    count: int = 100,
    variance: float = 6.0,
) -> npt.NDArray[np.float64]:
    """Wave kernel signature on the area-normalised spectrum, n x count."""

def runs() -> List[Dict[str, Any]]:
    """Every SHREC'15 run and baseline: name, participant, section, method, implemented,
    paper (NN, FT, ST, E, DCG or None)."""

_MeshLike = Union[Mesh, Tuple[npt.ArrayLike, npt.ArrayLike]]

class Descriptions(List[npt.NDArray[np.float32]]):
    """``describe``'s result: float32 descriptors with the run, its fitted model and warnings."""
    run: str
    model: bytes
    warnings: List[str]
    def __init__(
        self,
        items: Sequence[npt.NDArray[np.float32]] = ...,
        run: str = ...,
        model: bytes = ...,
        warnings: Sequence[str] = ...,
    ) -> None: ...

def describe(
    run: str,
    meshes: Union[_MeshLike, Sequence[_MeshLike]],
    *,
    seed: int = 0,
    cache: Optional[_PathLike] = None,
    reference: Optional[Tuple[Sequence[_MeshLike], Sequence[Hashable]]] = None,
    jobs: Optional[int] = None,
) -> Descriptions:
    """One descriptor per mesh for ``run``, fitting its database-level model on ``meshes``."""

def dissimilarity(
    run: str, descriptors: Sequence[npt.ArrayLike], *, model: Optional[bytes] = None
) -> npt.NDArray[np.float64]:
    """The N x N matrix of ``run``'s dissimilarity (pass ``describe``'s result)."""

def evaluate(
    matrix: npt.ArrayLike,
    labels: Union[_PathLike, Sequence[Hashable]],
    *,
    names: Optional[Sequence[str]] = None,
) -> Dict[str, Any]:
    """NN, FT, ST, E, DCG, PR curves, per model and per class, exactly as ``nonrigid eval``
    (its ``results.json`` entry, plus ``recall``)."""

class Index:
    """A retrieval index folder: fitted models and every shape's descriptors. Pickles as its
    path."""

    @staticmethod
    def open(path: _PathLike) -> "Index": ...
    @staticmethod
    def build(
        out: _PathLike,
        db: _PathLike,
        *,
        runs: Optional[Union[str, Sequence[str]]] = None,
        seed: int = 0,
        cache: Optional[_PathLike] = None,
        jobs: Optional[int] = None,
        keep_meshes: bool = True,
        skip_bad: bool = False,
        ann: Optional[bool] = None,
    ) -> "Index":
        """Builds an index of database folder ``db`` into ``out`` (as ``nonrigid index
        build``) and opens it."""
    @property
    def path(self) -> str: ...
    @property
    def runs(self) -> List[str]: ...
    @property
    def default_run(self) -> Optional[str]: ...
    @property
    def shapes(self) -> List[Dict[str, Any]]: ...
    def descriptors(self, run: str) -> List[npt.NDArray[np.float32]]: ...
    def describe(
        self, meshes: Union[_MeshLike, Sequence[_MeshLike]], run: Optional[str] = None
    ) -> List[npt.NDArray[np.float32]]: ...
    @overload
    def query(self, mesh: Mesh, top: int = 10, run: Optional[str] = None, *, ann: bool = False) -> List[Dict[str, Any]]: ...
    @overload
    def query(self, mesh: Sequence[_MeshLike], top: int = 10, run: Optional[str] = None, *, ann: bool = False) -> List[List[Dict[str, Any]]]: ...
    def query(self, mesh: Any, top: int = 10, run: Optional[str] = None, *, ann: bool = False) -> Any:
        """The ``top`` nearest shapes (rank, id, name, class, file, dissimilarity)."""
    def __len__(self) -> int: ...
