"""The exceptions nonrigid raises (the Rust extension looks them up here by name)."""

from __future__ import annotations

from typing import Optional


class NonrigidError(Exception):
    """Base class of every nonrigid-specific exception."""

    def __init__(self, message: str, path: Optional[str] = None, line: Optional[int] = None):
        super().__init__(message)
        self.path = path
        self.line = line


class MeshError(NonrigidError, ValueError):
    """A malformed mesh file or an invalid mesh (face index out of range, non-finite
    coordinate, ...). ``path`` and ``line`` name the file and 1-based line where known."""


class SpectralError(NonrigidError, RuntimeError):
    """The eigensolver failed (factorisation, dense solver)."""


class MethodError(NonrigidError, RuntimeError):
    """A run's fit or describe failed for a reason other than a bad mesh."""


class IndexFormatError(NonrigidError, ValueError):
    """A folder that is not an index this version reads (missing or other-version manifest,
    inconsistent files)."""
