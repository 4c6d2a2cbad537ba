"""The past of B traces that each take their own steps: one piecewise polynomial per trace.

:class:`TraceHistory` is the counterpart of :class:`~dobc_control.dde.history.DenseHistory`
for :class:`~dobc_control.dde.traces.TraceStepper`: trace ``b`` has its own piece boundaries
``tb[b, 0] = t0 < tb[b, 1] < ...`` and its own provisional piece (slot ``np[b]``), the step it
is taking.  A query of every trace at its own times is one :func:`numpy.searchsorted` on the
boundaries of all traces laid end to end, each row shifted by its own offset, so that the rows
form one increasing array.
"""

from __future__ import annotations

from collections.abc import Callable
from math import comb

import numpy as np

__all__ = ["TraceHistory", "powers_of"]


def powers_of(theta: np.ndarray, degree: int) -> np.ndarray:
    """``theta**k`` for ``k = 0..degree`` along a new last axis, by running products."""
    powers = np.empty((*theta.shape, degree + 1))
    powers[..., 0] = 1.0
    if degree:
        powers[..., 1] = theta
    for k in range(2, degree + 1):
        np.multiply(powers[..., k - 1], theta, out=powers[..., k])
    return powers


class TraceHistory:
    """Continuous extensions of B traces on their own step boundaries.

    Parameters
    ----------
    t0, tf : float
        Integration interval; the history applies for ``t <= t0``.
    y0 : ndarray, shape (B, nb)
        Each trace's state at ``t0``.
    history : callable or ndarray
        ``history(t)`` returning the B blocks flattened, shape ``(B nb,)``, or a constant of
        shape ``(B, nb)``.
    degree : int
        Polynomial degree of the continuous extension.
    lead : int, optional
        The delayed lookups (:meth:`lookup`) read only the first `lead` states of each trace
        (default all), which are kept in a storage of their own.
    window : float or None, optional
        Keep only the pieces needed for arguments ``>= t - window`` (the largest delay): when
        the storage fills, each trace drops its older pieces; ``None`` keeps everything.
    capacity : int, optional
        Initial number of pieces per trace (the storage doubles when dropping does not free
        a quarter of it).

    Notes
    -----
    Piece ``k`` of trace ``b`` covers ``[tb[b, k], tb[b, k + 1]]`` and holds the coefficient
    rows ``c[b, k, j]`` of ``y_b(tb[b, k] + theta h) = sum_j theta**j c[b, k, j]``.  Entries
    of ``tb`` past a trace's provisional piece hold ``tf + 1``, so that every row increases.
    """

    def __init__(
        self,
        t0: float,
        tf: float,
        y0: np.ndarray,
        history: Callable[[float], np.ndarray] | np.ndarray,
        degree: int,
        lead: int | None = None,
        window: float | None = None,
        capacity: int = 64,
    ) -> None:
        self.t0, self.tf = float(t0), float(tf)
        self.batch, self.nb = y0.shape
        self.degree = int(degree)
        self.lead = self.nb if lead is None else int(lead)
        self.window = window
        self._dropped = np.zeros(self.batch, dtype=bool)  # traces that dropped pieces
        self._history = history if callable(history) else None
        self._hconst = None if callable(history) else np.asarray(history, float).reshape(y0.shape)
        self._rows = np.arange(self.batch)
        # rows shifted by more than their span (tf + 1 - t0) are one increasing array
        self._offset = self._rows * (2.0 * (self.tf - self.t0) + 4.0)
        self._np = np.zeros(self.batch, dtype=np.intp)
        self._pow = np.arange(self.degree + 1, dtype=float)
        d1 = self.degree + 1
        self._binom = np.array([[comb(i, j) for i in range(d1)] for j in range(d1)], float)
        self._alloc(max(int(capacity), 4))

    # ------------------------------------------------------------------ storage
    def _alloc(self, cap: int, keep: int = 0) -> None:
        B, d1 = self.batch, self.degree + 1
        old = (self._tb, self._ih, self._c, self._c_lead) if keep else None
        self._cap = cap
        self._tb = np.full((B, cap + 1), self.tf + 1.0)
        self._ih = np.zeros((B, cap))
        self._c = np.zeros((B, cap, d1, self.nb))
        # the first `lead` states again, contiguous, for the delayed lookups
        self._c_lead = self._c if self.lead == self.nb else np.zeros((B, cap, d1, self.lead))
        if old is None:
            self._tb[:, 0] = self.t0
        else:
            # the committed pieces and the provisional ones (a trace may be mid-iteration)
            self._tb[:, : keep + 2] = old[0][:, : keep + 2]
            self._ih[:, : keep + 1] = old[1][:, : keep + 1]
            self._c[:, : keep + 1] = old[2][:, : keep + 1]
            self._c_lead[:, : keep + 1] = old[3][:, : keep + 1]
        self._keys = (self._tb + self._offset[:, None]).ravel()
        self._first = self._rows * (cap + 1) + 1
        self._n_commits = keep
        self._tb_flat, self._ih_flat = self._tb.ravel(), self._ih.ravel()

    @property
    def n_pieces(self) -> np.ndarray:
        """Committed pieces of each trace."""
        return self._np.copy()

    # ------------------------------------------------------------- provisional
    # Flat indices into the storage address every trace's provisional piece in one call.
    def open_steps(self, t_new: np.ndarray) -> None:
        """Let every trace's provisional piece end at its `t_new` (B,)."""
        end = self._rows * (self._cap + 1) + self._np + 1
        tb = self._tb_flat
        tb[end] = t_new
        self._keys[end] = t_new + self._offset
        self._ih_flat[end - self._rows - 1] = 1.0 / (t_new - tb[end - 1])

    def guess_steps(self, rows: np.ndarray, y: np.ndarray, f: np.ndarray) -> np.ndarray:
        """Fill the provisional pieces of `rows` with their previous piece continued (the
        tangent ``y + (t - t0) f`` before a trace's first step); return the predicted ends."""
        k = self._np[rows]
        h = self._tb[rows, k + 1] - self._tb[rows, k]
        first = k == 0
        if first.any():
            guess = np.zeros((rows.size, self.degree + 1, self.nb))
            guess[first, 0] = y[first]
            guess[first, 1] = h[first, None] * f[first]
            later = ~first
            guess[later] = self._continued(rows[later], k[later] - 1, h[later])
        else:
            guess = self._continued(rows, k - 1, h)
        self._store(rows * self._cap + k, guess)
        return guess.sum(axis=1)

    def _continued(self, rows: np.ndarray, k: np.ndarray, h: np.ndarray) -> np.ndarray:
        """Piece k of each of `rows` continued over the next h, re-expanded in its own theta:
        p(theta') with theta' = 1 + ratio theta."""
        ratio = h * self._ih[rows, k]
        return (ratio[:, None] ** self._pow)[:, :, None] * (self._binom @ self._c[rows, k])

    def write_steps(self, coefficients: np.ndarray) -> None:
        """Store every trace's coefficient rows ``(B, degree + 1, nb)`` as its provisional piece."""
        self._store(self._rows * self._cap + self._np, coefficients)

    def _store(self, pieces: np.ndarray, coefficients: np.ndarray) -> None:
        c = self._c
        c.reshape(-1, *c.shape[2:])[pieces] = coefficients
        lead = self._c_lead
        if lead is not c:
            lead.reshape(-1, *lead.shape[2:])[pieces] = coefficients[..., : self.lead]

    def commit(self, accept: np.ndarray) -> None:
        """Accept the provisional pieces of the traces where `accept` (B,) holds (their ends
        were set by :meth:`open_steps`)."""
        self._np += accept
        self._n_commits += 1
        if self._n_commits + 1 >= self._cap:
            # no trace holds more pieces than there were commits
            top = int(self._np.max())
            if top + 1 >= self._cap and not self._drop_old():
                self._alloc(2 * self._cap, keep=top)
            self._n_commits = int(self._np.max())

    def _drop_old(self) -> bool:
        """Drop each trace's pieces that end more than `window` before its last one; whether
        that freed a quarter of the storage."""
        if self.window is None:
            return False
        cap, npc = self._cap, self._np
        cut = self._tb[self._rows, npc] - self.window
        drop = (self._tb[:, 1:] < cut[:, None]).sum(axis=1)
        if int((npc - drop).max()) + 2 > (3 * cap) // 4:
            return False
        # row b moves left by drop[b]; its provisional piece (a trace may be mid-iteration)
        # moves along, the entries past it become the sentinel again
        shift = drop[:, None] + np.arange(cap)
        pieces = np.minimum(shift, cap - 1)
        self._c[:] = np.take_along_axis(self._c, pieces[:, :, None, None], axis=1)
        if self._c_lead is not self._c:
            self._c_lead[:] = np.take_along_axis(self._c_lead, pieces[:, :, None, None], axis=1)
        self._ih[:] = np.take_along_axis(self._ih, pieces, axis=1)
        ends = np.minimum(np.append(shift, drop[:, None] + cap, axis=1), cap)
        tb = np.take_along_axis(self._tb, ends, axis=1)
        tb[np.arange(cap + 1) > (npc - drop + 1)[:, None]] = self.tf + 1.0
        self._tb[:] = tb
        self._keys[:] = (tb + self._offset[:, None]).ravel()
        self._np = npc - drop
        self._dropped |= drop > 0
        return True

    # ----------------------------------------------------------------- lookups
    def lookup(self, t_delayed: np.ndarray, overlap: np.ndarray) -> np.ndarray:
        """Each trace at its own times: ``t_delayed`` (m, B) gives the first `lead` states of
        each trace, shape (m, B, lead).

        Trace ``b`` reads its provisional piece only where ``overlap[b]``; times before ``t0``
        are read from the initial history.
        """
        idx = self._keys.searchsorted(t_delayed + self._offset, "right")
        idx -= self._first
        np.minimum(idx, self._np + overlap - 1, out=idx)
        before = idx < 0
        any_before = before.any()
        if any_before:
            idx = np.maximum(idx, 0)
        piece = idx + self._rows * self._cap
        theta = t_delayed - self._tb_flat.take(piece + self._rows)
        theta *= self._ih_flat.take(piece)
        c = self._c_lead
        coefficients = c.reshape(-1, *c.shape[2:])[piece]
        out = np.einsum("mbk,mbkj->mbj", powers_of(theta, self.degree), coefficients)
        if any_before:
            if (before & self._dropped).any():
                raise ValueError(
                    f"a delayed time lies more than tau_max = {self.window} before its trace's "
                    "time: the delay exceeded tau_max"
                )
            self._from_history(out, before, t_delayed)
        return out

    def _from_history(self, out: np.ndarray, before: np.ndarray, t_delayed: np.ndarray) -> None:
        traces = np.nonzero(before)[1]
        width = out.shape[-1]
        if self._hconst is not None:
            out[before] = self._hconst[traces, :width]
            return
        nb = self.nb
        for (i, b), t in zip(np.argwhere(before), t_delayed[before].tolist(), strict=True):
            values = np.asarray(self._history(t), dtype=float).reshape(-1)[b * nb : (b + 1) * nb]
            out[i, b] = values[:width]
