"""The map arrangement: Torgerson's classical scaling to 2-D (Marks et al. 1997, §3.3).

Classical (Torgerson–Gower) scaling embeds ``n`` points given only their distances
``D``: double-centre the squared distances, ``B = -½ J D² J`` with ``J = I - 11ᵀ/n``,
and take the top two eigenpairs ``(λ, v)`` of ``B``; the coordinates are ``v √λ``. When
``D`` comes from points in a Euclidean space this equals principal-component analysis
of the centred points (Gower 1966), which is why the paper calls it fast and robust.
Negative eigenvalues (non-Euclidean distances such as Manhattan) are clipped to zero.

Signs of eigenvectors are arbitrary; we fix them so that each axis's largest-magnitude
component is positive, which makes the layout deterministic.

The quality of the layout is Kruskal's stress-1,
``sqrt(Σ (d_ij − ‖x_i − x_j‖)² / Σ d_ij²)`` over pairs: 0 is a perfect embedding.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
import scipy.linalg
import scipy.sparse.linalg
from scipy.spatial.distance import pdist

from ._distances import entry_distances

__all__ = ["MDSMap", "classical_scaling", "kruskal_stress"]

_DENSE_MAX = 400          # above this many points the top eigenpairs come from Lanczos iteration


def classical_scaling(D: np.ndarray, dims: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """Torgerson's classical scaling of a distance matrix.

    Parameters
    ----------
    D : ndarray, shape (n, n)
        Symmetric distances, zero diagonal.
    dims : int
        Embedding dimension.

    Returns
    -------
    X : ndarray, shape (n, dims)
        Centred coordinates; columns beyond the number of positive eigenvalues are zero.
    eigenvalues : ndarray, shape (dims,)
        The eigenvalues used, largest first (clipped at zero).
    """
    D = np.asarray(D, float)
    n = D.shape[0]
    if n == 0:
        return np.zeros((0, dims)), np.zeros(dims)
    D2 = D * D
    row = D2.mean(axis=1)
    B = -0.5 * (D2 - row[:, None] - row[None, :] + row.mean())
    k = min(dims, n)
    if n > _DENSE_MAX and k < n - 1:
        # Lanczos (ARPACK) for the top k of a large matrix; a fixed start vector keeps it deterministic
        lam, V = scipy.sparse.linalg.eigsh(B, k=k, which="LA", tol=0, v0=np.linspace(1.0, 2.0, n))
        o = np.argsort(lam)
        lam, V = lam[o], V[:, o]
    else:
        lam, V = scipy.linalg.eigh(B, subset_by_index=[n - k, n - 1], driver="evx")
    lam, V = lam[::-1], V[:, ::-1]                 # largest first
    lam = np.clip(lam, 0.0, None)
    # deterministic signs: the largest-|component| of each axis is positive
    pivot = np.argmax(np.abs(V), axis=0)
    V = V * np.where(V[pivot, np.arange(k)] < 0, -1.0, 1.0)
    X = np.zeros((n, dims))
    X[:, :k] = V * np.sqrt(lam)
    lam_full = np.zeros(dims)
    lam_full[:k] = lam
    return X, lam_full


def kruskal_stress(D: np.ndarray, X: np.ndarray) -> float:
    """Kruskal's stress-1 of an embedding ``X (n, k)`` against distances ``D (n, n)``."""
    D = np.asarray(D, float)
    n = D.shape[0]
    if n < 2:
        return 0.0
    iu = np.triu_indices(n, 1)
    e = pdist(np.asarray(X, float))               # same (i < j, row-major) order as iu
    d = D[iu]
    den = float(np.sum(d * d))
    if den == 0.0:
        return 0.0
    return float(np.sqrt(np.sum((d - e) ** 2) / den))


@dataclass
class MDSMap:
    """A 2-D map of the entries by classical scaling.

    Attributes
    ----------
    coords : ndarray, shape (n, 2)
        Coordinates in the units of the distances (centred at the origin).
    stress : float
        Kruskal stress-1 of ``coords`` against the distances.
    eigenvalues : ndarray, shape (2,)
        The two eigenvalues of the double-centred matrix that were used.
    """

    coords: np.ndarray
    stress: float
    eigenvalues: np.ndarray

    @property
    def n(self) -> int:
        return int(self.coords.shape[0])

    @classmethod
    def fit(cls, points=None, *, distances=None, metric="euclidean") -> "MDSMap":
        """Lay out ``points (n, k)`` (measured with ``metric``) or a ``distances (n, n)`` matrix."""
        D = entry_distances(points, distances=distances, metric=metric)
        X, lam = classical_scaling(D, 2)
        return cls(coords=X, stress=kruskal_stress(D, X), eigenvalues=lam)

    def normalised(self) -> np.ndarray:
        """Coordinates scaled by one factor so that the largest ``|coordinate|`` is 1."""
        m = float(np.max(np.abs(self.coords), initial=0.0))
        return self.coords / m if m > 0 else self.coords.copy()

    def to_json(self, ids: Sequence[str], *, on: str = "outputs") -> dict:
        """The gallery.json ``"arrangement"`` dict (see docs/gallery-format.md).

        ``coords`` are normalised to ``[-1, 1]`` (one factor for both axes, so the
        aspect ratio is kept); ``on`` says what the distances were measured on
        (``"outputs"`` or ``"media"``).
        """
        ids = list(ids)
        if len(ids) != self.n:
            raise ValueError(f"need {self.n} ids, got {len(ids)}")
        C = self.normalised()
        return {
            "kind": "map",
            "on": str(on),
            "coords": {str(i): [round(float(x), 6), round(float(y), 6)] for i, (x, y) in zip(ids, C)},
            "stress": float(self.stress),
        }
