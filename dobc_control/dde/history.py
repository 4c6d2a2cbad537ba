"""The past of a delay differential equation: the stepper's own continuous extensions.

:class:`DenseHistory` stores one polynomial in ``theta = (t - t_k) / (t_{k+1} - t_k)`` per
accepted step (the continuous extension of the Runge-Kutta pair, see
:mod:`dobc_control.dde.tableau`) and answers queries by time with :func:`numpy.searchsorted`,
like :class:`scipy.integrate.OdeSolution`.  Before the initial time it defers to the
user's history function (or constant).

Besides the committed pieces there is one *provisional* piece, the step being taken.  A delay
shorter than that step looks its argument up in the provisional piece, whose coefficients the
stepper refines by fixed-point iteration; lookups therefore never extrapolate silently.

With a finite ``window`` (the largest delay) pieces that end more than ``window`` before the
current time are dropped when storage would otherwise grow, so memory stays bounded on long
horizons.
"""

from __future__ import annotations

from bisect import bisect_right
from collections.abc import Callable
from math import comb

import numpy as np

__all__ = ["DenseHistory"]


class DenseHistory:
    """Piecewise-polynomial solution of a DDE, plus the initial history before ``t0``.

    Instances are created by :func:`dobc_control.dde.solve_dde`; with ``dense_output=True``
    one is returned as ``sol.sol`` and is callable.

    Parameters
    ----------
    t0 : float
        Initial time; the history applies for ``t <= t0``.
    y0 : ndarray, shape (n,)
        State at ``t0``.
    history : callable or ndarray
        ``history(t)`` for ``t <= t0`` returning shape ``(n,)``, or a constant array.
    degree : int
        Polynomial degree of the continuous extension.
    window : float or None, optional
        Keep only the pieces needed for arguments ``>= t - window``; ``None`` keeps all.
    batch : int or None, optional
        Number of equal state blocks looked up independently by :meth:`lookup_blocks`.
    capacity : int, optional
        Initial number of pieces the storage holds.
    on_drop : callable, optional
        Called as ``on_drop(t)`` just before the pieces ending at or before ``t`` are
        dropped, so that whoever needs them (``t_eval`` output) can read them first.

    Notes
    -----
    Piece ``k`` covers ``[tb[k], tb[k+1]]`` and holds the coefficient rows ``c[k, j]`` of
    ``y(tb[k] + theta (tb[k+1] - tb[k])) = sum_j theta**j c[k, j]``.  Pieces ``0..n-1`` are
    committed; slot ``n`` is the provisional piece of the step in progress.
    """

    def __init__(
        self,
        t0: float,
        y0: np.ndarray,
        history: Callable[[float], np.ndarray] | np.ndarray,
        degree: int,
        *,
        window: float | None = None,
        batch: int | None = None,
        capacity: int = 64,
        on_drop: Callable[[float], None] | None = None,
    ) -> None:
        self.t0 = float(t0)
        self.n = int(y0.size)
        self.degree = int(degree)
        self.batch = batch
        self.window = window
        self._on_drop = on_drop
        self._y0 = np.array(y0, dtype=float).reshape(self.n)
        if callable(history):
            self._history = history
            self._hconst = None
        else:
            self._history = None
            self._hconst = np.asarray(history, dtype=float).reshape(self.n)
        self._nb = self.n // batch if batch else self.n
        self._hconst2 = None if self._hconst is None else self._hconst.reshape(-1, self._nb)
        self._alloc(max(int(capacity), 4))
        self._tb[0] = self.t0
        # Python mirrors of the boundaries and inverse lengths: the few arguments of one step
        # are located with bisect and scalar arithmetic, cheaper than numpy calls
        self._tbl: list[float] = [self.t0]
        self._ihl: list[float] = []
        self._np = 0  # committed pieces; the provisional piece is slot self._np
        self._origin = True  # piece 0 starts at t0 (nothing dropped yet)
        self._lo = 0  # cached lower search bound for step lookups (arguments mostly advance)
        self._k = 0  # cached piece for scalar dense-output queries
        self._pow = np.arange(self.degree + 1, dtype=float)
        d1 = self.degree + 1
        # binom[j, i] = C(i, j): re-expands a polynomial about the end of its piece
        self._binom = np.array([[comb(i, j) for i in range(d1)] for j in range(d1)], float)

    # ------------------------------------------------------------------ storage
    def _alloc(self, cap: int) -> None:
        d1 = self.degree + 1
        self._cap = cap
        self._tb = np.zeros(cap + 1)
        self._ih = np.zeros(cap)
        self._c = np.zeros((cap, d1, self.n))
        self._refresh_views()

    def _refresh_views(self) -> None:
        if self.batch:
            # rows (piece, power, trace) of nb values: block b of coefficient k of piece i is
            # row (i * (degree + 1) + k) * B + b, so a batch lookup is one `take`
            self._c_rows = self._c.reshape(-1, self._nb)
            self._row_step = (np.arange(self.degree + 1) * self.batch)[None, :]

    def _make_room(self) -> None:
        """Drop pieces older than the window, or grow the storage (amortised O(1))."""
        n = self._np
        if self.window is not None:
            cut = self._tb[n] - self.window
            j = int(np.searchsorted(self._tb[: n + 1], cut, side="right")) - 1
            if j >= self._cap // 4:
                if self._on_drop is not None:
                    self._on_drop(float(self._tb[j]))
                keep = n - j
                self._c[:keep] = self._c[j:n]
                self._tb[: keep + 1] = self._tb[j : n + 1]
                self._ih[:keep] = self._ih[j:n]
                del self._tbl[:j]
                del self._ihl[:j]
                self._np = keep
                self._origin = False
                self._lo = 0
                self._k = 0
                return
        old_tb, old_ih, old_c = self._tb, self._ih, self._c
        self._alloc(2 * self._cap)
        self._tb[: n + 1] = old_tb[: n + 1]
        self._ih[:n] = old_ih[:n]
        self._c[:n] = old_c[:n]

    @property
    def n_pieces(self) -> int:
        """Number of committed pieces currently stored."""
        return self._np

    @property
    def capacity(self) -> int:
        """Number of pieces the storage can hold before it is compacted or grown."""
        return self._cap

    @property
    def t_min(self) -> float:
        """Oldest time with stored solution (``-inf`` while the initial history is kept)."""
        return -np.inf if self._origin else float(self._tb[0])

    @property
    def t_max(self) -> float:
        """End of the last committed piece."""
        return float(self._tb[self._np])

    # ------------------------------------------------------------- provisional
    def slot(self) -> np.ndarray:
        """Coefficient rows ``(degree + 1, n)`` of the provisional piece (a writable view)."""
        return self._c[self._np]

    def open_step(self, t_new: float) -> None:
        """Let the provisional piece span ``[t_max, t_new]``."""
        n = self._np
        tbl = self._tbl
        ih = 1.0 / (t_new - tbl[n])
        self._tb[n + 1] = t_new
        self._ih[n] = ih
        if len(tbl) > n + 1:
            tbl[n + 1] = t_new
            self._ihl[n] = ih
        else:
            tbl.append(t_new)
            self._ihl.append(ih)

    def guess_step(self, y0: np.ndarray, f0: np.ndarray) -> None:
        """Fill the provisional piece with a predictor for the step being taken.

        The previous piece is continued past its end (re-expanded about the new step), or,
        before the first step, the tangent line ``y0 + (t - t0) f0`` is used.  The stepper
        replaces this guess by the step's own continuous extension and iterates.
        """
        n = self._np
        slot = self._c[n]
        h = self._tb[n + 1] - self._tb[n]
        if n == 0:
            slot[:] = 0.0
            slot[0] = y0
            slot[1] = h * f0
            return
        r = h * self._ih[n - 1]
        # p(theta') with theta' = 1 + r theta, expanded in powers of theta
        m = self._binom * (r**self._pow)[:, None]
        np.dot(m, self._c[n - 1], out=slot)

    def commit(self) -> None:
        """Accept the provisional piece (its end time was set by :meth:`open_step`)."""
        self._np += 1
        if self._np >= self._cap:
            self._make_room()

    # ----------------------------------------------------------------- lookups
    def _locate(self, t_delayed: np.ndarray, overlap: bool) -> tuple[np.ndarray, int]:
        """Piece of each argument (``-1`` before the stored solution) and the smallest one.

        The search starts at the piece of the previous call's smallest argument, since the
        delayed arguments of successive steps mostly advance; an argument before that piece
        shows up as index ``lo - 1`` and triggers a search of the whole store.
        """
        end = self._np + 1 if overlap else self._np
        lo = self._lo
        tb = self._tb
        idx = tb[lo:end].searchsorted(t_delayed, "right")
        if lo:
            idx += lo - 1
            imin = int(idx.min())
            if imin < lo:
                idx = tb[:end].searchsorted(t_delayed, "right")
                idx -= 1
                imin = int(idx.min())
        else:
            idx -= 1
            imin = int(idx.min())
        self._lo = imin if imin > 0 else 0
        return idx, imin

    def _too_old(self, t: float) -> ValueError:
        return ValueError(
            f"a delayed time t - tau = {t:.17g} lies more than tau_max = {self.window} "
            f"before the step start {self._tb[self._np]:.17g}: the delay exceeded tau_max"
        )

    def _check_window(self, t_delayed: np.ndarray) -> None:
        earliest = float(t_delayed.min())
        if earliest < self._tb[self._np] - self.window * (1 + 1e-12):
            raise self._too_old(earliest)

    def _basis(
        self, t_delayed: np.ndarray, overlap: bool
    ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray]:
        """Piece index, mask of times before the store (or None) and power basis of ``t_delayed``.

        Shared by :meth:`lookup` and :meth:`lookup_blocks`: the arguments before the stored
        solution get piece 0 here and are overwritten from the history by the caller.
        """
        idx, imin = self._locate(t_delayed, overlap)
        if self.window is not None:
            self._check_window(t_delayed)
        mask = None
        if imin < 0:
            mask = idx < 0
            if not self._origin:
                raise self._too_old(float(t_delayed[mask][0]))
            idx = np.maximum(idx, 0)
        th = t_delayed - self._tb.take(idx)
        th *= self._ih.take(idx)
        return idx, mask, self._powers(th)

    def _powers(self, th: np.ndarray) -> np.ndarray:
        """The power basis ``th**k``, ``k = 0..degree``, as rows, by running products."""
        v = np.empty((th.size, self.degree + 1))
        v[:, 0] = 1.0
        v[:, 1] = th
        for k in range(2, self.degree + 1):
            np.multiply(v[:, k - 1], th, out=v[:, k])
        return v

    def lookup(self, t_delayed: np.ndarray, overlap: bool) -> np.ndarray:
        """Values at the (clamped) delayed times ``t_delayed`` (``t - tau(t)`` at stage times).

        Parameters
        ----------
        t_delayed : ndarray, shape (m,)
            Query times, none later than the end of the provisional piece.
        overlap : bool
            Whether the provisional piece may be used (some ``t_delayed`` exceed ``t_max``).

        Returns
        -------
        ndarray, shape (m, n)
        """
        if t_delayed.size <= 16:
            out = self._lookup_few(t_delayed.tolist(), overlap)
            if out is not None:
                return out
        idx, mask, v = self._basis(t_delayed, overlap)
        out = np.matmul(v[:, None, :], self._c[idx])[:, 0, :]
        if mask is None:
            return out
        if self._hconst is not None:
            out[mask] = self._hconst
        else:
            hist = self._history
            for i in np.flatnonzero(mask):
                out[i] = hist(float(t_delayed[i]))
        return out

    def _lookup_few(self, delayed: list[float], overlap: bool) -> np.ndarray | None:
        """:meth:`lookup` for a handful of arguments, or ``None`` if one precedes the store."""
        tbl = self._tbl
        ihl = self._ihl
        end = self._np + 1 if overlap else self._np
        lo = self._lo
        ks = []
        ths = []
        for a in delayed:
            k = bisect_right(tbl, a, lo if a >= tbl[lo] else 0, end) - 1
            if k < 0:
                return None
            ths.append((a - tbl[k]) * ihl[k])
            ks.append(k)
        kmin = min(ks)
        self._lo = kmin
        if self.window is not None and min(delayed) < tbl[self._np] - self.window * (1 + 1e-12):
            raise self._too_old(min(delayed))
        # the power basis in one call: cheaper than running products in Python
        v = np.power.outer(ths, self._pow)
        # one row at a time (not one product per piece), so that a value does not depend on
        # the other arguments of the call
        return np.matmul(v[:, None, :], self._c[ks])[:, 0, :]

    def lookup_blocks(self, t_delayed: np.ndarray, blk: np.ndarray, overlap: bool) -> np.ndarray:
        """Values of single state blocks at their own delayed arguments (batch mode).

        Parameters
        ----------
        t_delayed : ndarray, shape (m,)
            Query times.
        blk : ndarray of int, shape (m,)
            Block (trace) whose state is wanted at each query time.
        overlap : bool
            Whether the provisional piece may be used.

        Returns
        -------
        ndarray, shape (m, n // batch)
        """
        idx, mask, v = self._basis(t_delayed, overlap)
        rows = (idx * ((self.degree + 1) * self.batch) + blk)[:, None] + self._row_step
        out = np.einsum("ik,ikj->ij", v, self._c_rows.take(rows, axis=0))
        if mask is None:
            return out
        if self._hconst2 is not None:
            out[mask] = self._hconst2[blk[mask]]
        else:
            hist = self._history
            nb = self._nb
            for i in np.flatnonzero(mask):
                b = int(blk[i])
                out[i] = np.asarray(hist(float(t_delayed[i])), float).reshape(-1)[
                    b * nb : (b + 1) * nb
                ]
        return out

    # ------------------------------------------------------------ dense output
    def _history_value(self, t: float) -> np.ndarray:
        if self._hconst is not None:
            return self._hconst.copy()
        return np.asarray(self._history(t), dtype=float).reshape(self.n)

    def _scalar(self, t: float) -> np.ndarray:
        tb = self._tb
        n = self._np
        if t <= self.t0 and self._origin:
            return self._y0.copy() if t == self.t0 else self._history_value(t)
        if not (tb[0] <= t <= tb[n]):
            raise ValueError(
                f"t = {t!r} is outside the stored solution [{tb[0]:.17g}, {tb[n]:.17g}]"
            )
        k = self._k
        if not (k < n and tb[k] <= t <= tb[k + 1]):
            k = min(int(np.searchsorted(tb[: n + 1], t, side="right")) - 1, n - 1)
            self._k = k
        th = (t - tb[k]) * self._ih[k]
        return (th**self._pow) @ self._c[k]

    def __call__(self, t: float | np.ndarray) -> np.ndarray:
        """Evaluate the solution (or the initial history for ``t < t0``).

        Parameters
        ----------
        t : float or array_like, shape (m,)
            Times within ``[t_min, t_max]``.

        Returns
        -------
        ndarray
            Shape ``(n,)`` for scalar ``t``, otherwise ``(n, m)``.
        """
        ta = np.asarray(t, dtype=float)
        if ta.ndim == 0:
            return self._scalar(float(ta))
        if ta.ndim != 1:
            raise ValueError(f"t must be a scalar or 1-D array, got shape {ta.shape}")
        out = np.empty((self.n, ta.size))
        n = self._np
        tb = self._tb
        past = ta < self.t0 if self._origin else np.zeros(ta.size, bool)
        inside = ~past
        if inside.any():
            ti = ta[inside]
            if ti.min() < tb[0] or ti.max() > tb[n] or (n == 0 and ti.max() > tb[0]):
                raise ValueError(
                    f"t must lie within the stored solution [{tb[0]:.17g}, {tb[n]:.17g}]"
                )
            if n == 0:
                out[:, inside] = self._y0[:, None]
            else:
                idx = np.clip(np.searchsorted(tb[: n + 1], ti, side="right") - 1, 0, n - 1)
                th = (ti - tb[idx]) * self._ih[idx]
                v = th[:, None] ** self._pow
                out[:, inside] = np.matmul(v[:, None, :], self._c[idx])[:, 0, :].T
        for i in np.flatnonzero(past):
            out[:, i] = self._history_value(float(ta[i]))
        return out
