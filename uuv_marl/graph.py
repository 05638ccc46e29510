"""Communication graph for coordination (paper §4.1, docs/controller.md).

``A[i, j] = 1`` means vehicle *i* receives γ_j from vehicle *j* (j ∈ N_i).  Directed graphs
are allowed; the paper's own A is not symmetric but balanced and strongly connected, so
consensus still holds.  Graphs that are not strongly connected are rejected.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import breadth_first_order

from uuv_marl.errors import GraphError


class CommGraph:
    """A validated directed communication graph with its normalised Laplacian D⁻¹L."""

    def __init__(self, adjacency):
        A = np.asarray(adjacency, dtype=np.float64)
        if A.ndim != 2 or A.shape[0] != A.shape[1] or A.shape[0] < 1:
            raise GraphError("adjacency", f"must be a square n×n matrix, got shape {A.shape}")
        if not np.all((A == 0) | (A == 1)):
            raise GraphError("adjacency", "entries must be 0 or 1")
        if np.any(np.diag(A) != 0):
            raise GraphError("adjacency", "diagonal must be 0 (no self-loops)")
        n = A.shape[0]
        self.A = A
        self.n = n
        self.degree = A.sum(axis=1)
        if n > 1:
            lonely = np.nonzero(self.degree == 0)[0]
            if lonely.size:
                raise GraphError(
                    "adjacency",
                    "vehicles " + ", ".join(map(str, lonely)) + " have no neighbours "
                    "(zero in-degree), so D⁻¹ is undefined",
                )
            self._check_strongly_connected()

    @classmethod
    def from_neighbours(cls, neighbours: Sequence[Sequence[int]]) -> CommGraph:
        """Build from 0-based neighbour lists: ``neighbours[i]`` = N_i."""
        n = len(neighbours)
        A = np.zeros((n, n))
        for i, nb in enumerate(neighbours):
            for j in nb:
                if not 0 <= int(j) < n:
                    raise GraphError(f"neighbours[{i}]", f"index {j} out of range 0..{n - 1}")
                A[i, int(j)] = 1.0
        return cls(A)

    def _check_strongly_connected(self) -> None:
        # Information flows j -> i when A[i, j] = 1.  Reach all from 0 and 0 from all.
        flow = csr_matrix(self.A.T)  # edge j -> i
        fwd = set(breadth_first_order(flow, 0, directed=True, return_predecessors=False))
        bwd = set(breadth_first_order(flow.T.tocsr(), 0, directed=True, return_predecessors=False))
        no_recv = sorted(set(range(self.n)) - fwd)
        no_send = sorted(set(range(self.n)) - bwd)
        if no_recv or no_send:
            parts = []
            if no_recv:
                parts.append(
                    "vehicles "
                    + ", ".join(map(str, no_recv))
                    + " never receive information from vehicle 0"
                )
            if no_send:
                parts.append(
                    "vehicle 0 never receives information from vehicles "
                    + ", ".join(map(str, no_send))
                )
            raise GraphError(
                "adjacency",
                "graph is not strongly connected (unreachable vehicles): " + "; ".join(parts),
            )

    @property
    def laplacian(self) -> np.ndarray:
        """L = D − A."""
        return np.diag(self.degree) - self.A

    @property
    def D_inv_L(self) -> np.ndarray:
        """D⁻¹ L = I − D⁻¹ A (the normalised Laplacian of eq. (37))."""
        if self.n == 1:
            return np.zeros((1, 1))
        return self.laplacian / self.degree[:, None]

    @property
    def is_symmetric(self) -> bool:
        return bool(np.array_equal(self.A, self.A.T))

    @property
    def is_balanced(self) -> bool:
        return bool(np.array_equal(self.A.sum(axis=0), self.A.sum(axis=1)))

    def neighbours(self, i: int) -> list[int]:
        return [int(j) for j in np.nonzero(self.A[i])[0]]

    def coordination_error(self, gamma: np.ndarray) -> np.ndarray:
        """γ̃ = D⁻¹ L γ, eq. (37); γ shaped (…, n)
        (:func:`uuv_marl.coordination.coordination_error_i` per row)."""
        from uuv_marl.coordination import coordination_errors  # numba, only when used

        g = np.asarray(gamma, dtype=np.float64)
        if g.shape[-1:] != (self.n,):
            raise GraphError("gamma", f"last axis must have length {self.n}, got shape {g.shape}")
        flat = np.ascontiguousarray(g.reshape(-1, self.n))
        out = np.empty_like(flat)
        coordination_errors(flat, self.A, self.degree, out)
        return out.reshape(g.shape)
