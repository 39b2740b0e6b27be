"""A small sparse MILP container: named variable blocks and named row blocks.

The formulations (:mod:`expert.formulations`) describe a model as a
recipe of blocks — variables, then one function per constraint block, then the objective — into
a :class:`MilpModel`. Building never solves: :meth:`MilpModel.to_highs` hands the finished
model to HiGHS in one go through highspy's array API (``addCols`` / ``addRows`` with numpy
CSR arrays) and names every column and row, so that ``writeModel("plan.lp")`` reads like the
mathematics::

    energy_dynamics(3): +1 E(4) -0.9979 E(3) -6.73e-07 u(3) = -0.0925

Naming rule: a block ``name`` with index ``(i, a, b)`` is called ``name(i,a,b)``; HiGHS's LP
writer keeps parentheses and commas (it drops names with square brackets).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import highspy
import numpy as np
import scipy.sparse as sp

INF = highspy.kHighsInf
"""HiGHS's infinity (``inf``)."""

Term = tuple[np.ndarray, "float | np.ndarray"]
"""One term of a row block: column indices (m,) or (m, k) and coefficients broadcast to them."""


@dataclass(frozen=True)
class RowBlock:
    """Rows ``start … stop−1`` of the model, added by one constraint block."""

    name: str
    start: int
    stop: int

    @property
    def rows(self) -> np.ndarray:
        """The row indices of the block."""
        return np.arange(self.start, self.stop)

    def __len__(self) -> int:
        return self.stop - self.start


class MilpModel:
    """Columns, rows and objective of a MILP, kept as numpy arrays until :meth:`to_highs`.

    Attributes:
        name: Model name (written into the LP file's comment).
        variables: Column indices of each variable block, shaped like the block.
        row_blocks: The :class:`RowBlock` of each constraint block, in insertion order.
        binary_blocks: Names of the variable blocks declared binary.
    """

    def __init__(self, name: str = "limetime") -> None:
        self.name = name
        self.variables: dict[str, np.ndarray] = {}
        self.row_blocks: dict[str, RowBlock] = {}
        self.binary_blocks: list[str] = []
        self._lb: list[np.ndarray] = []
        self._ub: list[np.ndarray] = []
        self._cost: list[np.ndarray] = []
        self._integer: list[np.ndarray] = []
        self._col_names: list[str] = []
        self._row_lo: list[np.ndarray] = []
        self._row_hi: list[np.ndarray] = []
        self._row_names: list[str] = []
        self._entries: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        self._extra_cost: list[tuple[np.ndarray, np.ndarray]] = []
        self.n_cols = 0
        self.n_rows = 0

    # ------------------------------------------------------------------ columns
    def add_variables(
        self,
        name: str,
        shape: int | tuple[int, ...],
        *,
        lb: float | np.ndarray = 0.0,
        ub: float | np.ndarray = INF,
        binary: bool = False,
    ) -> np.ndarray:
        """Add a block of variables; returns their column indices shaped ``shape``.

        Args:
            name: Block name; column ``(i, j)`` is called ``name(i,j)``.
            shape: Block shape.
            lb: Lower bounds, broadcast to ``shape``.
            ub: Upper bounds, broadcast to ``shape``.
            binary: Declare the block binary (bounds [0, 1], integer).
        """
        if name in self.variables:
            raise ValueError(f"variable block {name!r} already exists in model {self.name!r}")
        shape = (shape,) if isinstance(shape, int) else tuple(shape)
        count = int(np.prod(shape))
        idx = np.arange(self.n_cols, self.n_cols + count).reshape(shape)
        if binary:
            lb, ub = 0.0, 1.0
            self.binary_blocks.append(name)
        self._lb.append(np.broadcast_to(np.asarray(lb, dtype=float), shape).ravel())
        self._ub.append(np.broadcast_to(np.asarray(ub, dtype=float), shape).ravel())
        self._cost.append(np.zeros(count))
        self._integer.append(np.full(count, binary))
        self._col_names.extend(f"{name}({','.join(map(str, k))})" for k in np.ndindex(*shape))
        self.variables[name] = idx
        self.n_cols += count
        return idx

    def add_objective(self, cols: np.ndarray, coefs: float | np.ndarray) -> None:
        """Add ``Σ coefs · x[cols]`` to the (minimised) objective."""
        cols = np.asarray(cols)
        self._extra_cost.append(
            (cols.ravel(), np.broadcast_to(np.asarray(coefs, dtype=float), cols.shape).ravel())
        )

    # ------------------------------------------------------------------ rows
    def add_constraints(
        self,
        name: str,
        terms: Sequence[Term],
        *,
        lo: float | np.ndarray = -INF,
        hi: float | np.ndarray = INF,
        labels: Sequence[str] | None = None,
    ) -> RowBlock:
        """Add the rows ``lo ≤ Σ_terms coefs · x[cols] ≤ hi`` as one named block.

        Args:
            name: Block name; row ``k`` is called ``name(label_k)``.
            terms: ``(cols, coefs)`` pairs; ``cols`` has shape (m,) or (m, k) — the first axis
                is the row — and ``coefs`` broadcasts to it.
            lo: Row lower bounds (m,) or scalar.
            hi: Row upper bounds (m,) or scalar.
            labels: Row labels; default ``0 … m−1``.

        Returns:
            The :class:`RowBlock` (row indices, for reading values back with ``constrValue``).
        """
        if name in self.row_blocks:
            raise ValueError(f"row block {name!r} already exists in model {self.name!r}")
        if not terms:
            raise ValueError(f"row block {name!r} needs at least one term")
        m = int(np.asarray(terms[0][0]).shape[0])
        for cols, coefs in terms:
            cols = np.asarray(cols, dtype=np.int64)
            if cols.shape[0] != m:
                raise ValueError(
                    f"row block {name!r}: every term needs {m} rows, got shape {cols.shape}"
                )
            vals = np.broadcast_to(np.asarray(coefs, dtype=float), cols.shape)
            rows = np.broadcast_to(
                np.arange(self.n_rows, self.n_rows + m).reshape((m,) + (1,) * (cols.ndim - 1)),
                cols.shape,
            )
            self._entries.append((rows.ravel(), cols.ravel(), vals.ravel()))
        self._row_lo.append(np.broadcast_to(np.asarray(lo, dtype=float), (m,)).copy())
        self._row_hi.append(np.broadcast_to(np.asarray(hi, dtype=float), (m,)).copy())
        labels = [str(k) for k in range(m)] if labels is None else list(labels)
        if len(labels) != m:
            raise ValueError(f"row block {name!r}: {len(labels)} labels for {m} rows")
        self._row_names.extend(f"{name}({label})" for label in labels)
        block = RowBlock(name, self.n_rows, self.n_rows + m)
        self.row_blocks[name] = block
        self.n_rows += m
        return block

    # ------------------------------------------------------------------ views
    @property
    def n_binaries(self) -> int:
        """Number of binary columns."""
        return int(sum(self.variables[b].size for b in self.binary_blocks))

    @property
    def lower(self) -> np.ndarray:
        """Column lower bounds."""
        return np.concatenate(self._lb) if self._lb else np.zeros(0)

    @property
    def upper(self) -> np.ndarray:
        """Column upper bounds."""
        return np.concatenate(self._ub) if self._ub else np.zeros(0)

    @property
    def cost(self) -> np.ndarray:
        """Objective coefficients."""
        c = np.concatenate(self._cost) if self._cost else np.zeros(0)
        for cols, vals in self._extra_cost:
            np.add.at(c, cols, vals)
        return c

    @property
    def matrix(self) -> sp.csr_matrix:
        """The constraint matrix (duplicates summed)."""
        if not self._entries:
            return sp.csr_matrix((self.n_rows, self.n_cols))
        rows = np.concatenate([e[0] for e in self._entries])
        cols = np.concatenate([e[1] for e in self._entries])
        vals = np.concatenate([e[2] for e in self._entries])
        mat = sp.coo_matrix((vals, (rows, cols)), shape=(self.n_rows, self.n_cols)).tocsr()
        mat.eliminate_zeros()
        return mat

    @property
    def row_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Row lower and upper bounds."""
        if not self._row_lo:
            return np.zeros(0), np.zeros(0)
        return np.concatenate(self._row_lo), np.concatenate(self._row_hi)

    @property
    def column_names(self) -> list[str]:
        """Every column's name."""
        return list(self._col_names)

    @property
    def row_names(self) -> list[str]:
        """Every row's name."""
        return list(self._row_names)

    def values(self, x: np.ndarray, block: str) -> np.ndarray:
        """The solution values of a variable block, shaped like the block."""
        return np.asarray(x)[self.variables[block]]

    # ------------------------------------------------------------------ HiGHS
    def to_highs(self) -> highspy.Highs:
        """A silent :class:`highspy.Highs` holding this model, every column and row named."""
        h = highspy.Highs()
        h.setOptionValue("output_flag", False)
        empty_i = np.empty(0, dtype=np.int32)
        h.addCols(self.n_cols, self.cost, self.lower, self.upper, 0, empty_i, empty_i, np.empty(0))
        integer = np.concatenate(self._integer) if self._integer else np.zeros(0, dtype=bool)
        int_cols = np.flatnonzero(integer).astype(np.int32)
        if int_cols.size:
            h.changeColsIntegrality(
                int_cols.size, int_cols, np.full(int_cols.size, 1, dtype=np.uint8)
            )
        mat = self.matrix
        lo, hi = self.row_bounds
        h.addRows(
            self.n_rows,
            lo,
            hi,
            mat.nnz,
            mat.indptr[:-1].astype(np.int32),
            mat.indices.astype(np.int32),
            mat.data.astype(float),
        )
        for j, col in enumerate(self._col_names):
            h.passColName(j, col)
        for r, row in enumerate(self._row_names):
            h.passRowName(r, row)
        return h
