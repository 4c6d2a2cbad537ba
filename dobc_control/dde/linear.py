r"""Linear right-hand sides with time-varying coefficients, evaluated a whole step at a time.

Many delay equations, the closed loops of this package among them, are linear in the current
and the delayed state:

.. math::

    f(t, y, y_d) = A(t)\, y + A_d(t)\, y_d + c(t).

The coefficients depend on time only, so :func:`~dobc_control.dde.solve_dde` can have them at
all the stage times of a step in one vectorised call before the first stage.  Each
Runge-Kutta stage then costs one matrix-vector product, and when a step has to be iterated
(a delay shorter than the step) only the delayed term is recomputed.  The method is
unchanged: the stages are the same numbers (to round-off) as with the plain call.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["LinearRHS"]


class LinearRHS:
    r"""Base class of right-hand sides :math:`f(t, y, y_d) = A(t) y + A_d(t) y_d + c(t)`.

    Subclasses implement :meth:`stage_matrices`; calling the object gives ``f(t, y, y_d)``,
    so it can be used wherever a plain right-hand side is expected.

    See Also
    --------
    solve_dde : the stepper that uses the coefficients.
    ClosedLoopRHS : the closed loop's right-hand side.

    Examples
    --------
    :math:`y' = -\sin(t)\, y - y(t - 1)`, stepped through its coefficients; the same
    equation as a plain function gives the same steps:

    >>> import numpy as np
    >>> from dobc_control.dde import LinearRHS, solve_dde
    >>> class Damped(LinearRHS):
    ...     def stage_matrices(self, times):
    ...         return -np.sin(times)[:, None, None], -np.ones((1, 1)), None
    >>> fast = solve_dde(Damped(), (0.0, 5.0), np.ones(1), 1.0)
    >>> plain = solve_dde(lambda t, y, yd: -np.sin(t) * y - yd, (0.0, 5.0), np.ones(1), 1.0)
    >>> fast.nfev == plain.nfev and bool(np.allclose(fast.y, plain.y, rtol=0, atol=1e-13))
    True
    """

    def stage_matrices(self, times: NDArray) -> tuple[NDArray, NDArray, NDArray | None]:
        """:math:`A`, :math:`A_d` and :math:`c` at each of ``times``.

        Parameters
        ----------
        times : ndarray, shape (m,)
            Stage times of one step.

        Returns
        -------
        A : ndarray, shape (m, n, n), or (n, n) when it does not depend on time
        A_d : ndarray, shape (m, n, n) or (n, n); with ``k`` delays (m, k, n, n) or (k, n, n)
        c : ndarray of shape (m, n), or None for no forcing

        In batch mode (``B`` traces of ``nb`` states) the matrices are one per trace, of
        shape (m, B, nb, nb), or (nb, nb) shared, and ``c`` has shape (m, B, nb).
        """
        raise NotImplementedError

    def stage_joint(self, times: NDArray, out: NDArray) -> None:
        r"""Write :math:`[A(t_i) \mid A_d(t_i) \mid c(t_i)]` of one trace and one delay into `out`.

        The layout the stepper multiplies by :math:`[y_i;\ y_d;\ 1]`, one product per stage.
        This default fills it from :meth:`stage_matrices`; a subclass that can write the
        coefficients in place (one product for all the stage times) overrides it.

        Parameters
        ----------
        times : ndarray, shape (m,)
            Stage times of one step.
        out : ndarray, shape (m, n, 2 n + 1)
            Filled in place; its last column is ``c`` (zero without forcing).
        """
        A, A_d, c = self.stage_matrices(times)
        n = out.shape[1]
        out[:, :, :n] = A
        out[:, :, n : 2 * n] = A_d
        if c is None:
            out[:, :, 2 * n] = 0.0
        else:
            out[:, :, 2 * n] = np.asarray(c).reshape(times.size, n)

    def __call__(self, t: float, y: NDArray, y_delayed: NDArray) -> NDArray:
        """``f(t, y, y_d)`` from :meth:`stage_matrices` at the single time ``t``.

        ``y_delayed`` is shaped as :func:`~dobc_control.dde.solve_dde` passes it: (n,), (k, n)
        for ``k`` delays, or (B, nb) in batch mode (then ``y`` is the B blocks, (B nb,)).
        """
        A, A_d, c = self.stage_matrices(np.array([float(t)]))
        y = np.asarray(y, dtype=float)
        y_delayed = np.asarray(y_delayed, dtype=float)
        batch = y_delayed.ndim == 2 and y_delayed.shape[1] != y.size
        several = y_delayed.ndim == 2 and not batch
        # drop the time axis of per-time coefficients; (k, n, n) is a constant A_d of k delays
        A = A if A.ndim == 2 else A[0]
        A_d = A_d if A_d.ndim == 2 or (several and A_d.ndim == 3) else A_d[0]
        if several:  # (a batch of one trace reads the same way)
            dy = A @ y + delayed_term(A_d, y_delayed).sum(axis=0)
        else:
            Y = y.reshape(y_delayed.shape)  # (B, nb) in batch mode, else y itself
            dy = np.matmul(A, Y[..., None])[..., 0] + delayed_term(A_d, y_delayed)
        dy = dy.reshape(y.shape)
        return dy if c is None else dy + np.asarray(c)[0].reshape(y.shape)


def delayed_term(A_d: NDArray, y_delayed: NDArray, several: bool = False) -> NDArray:
    r""":math:`A_d(t_i)\, y_d(t_i)` at each stage time (summed over the delays if `several`).

    ``y_delayed`` has shape (m, n), (m, k, n) for ``k`` delays, or (m, B, nb) in batch mode,
    and ``A_d`` the matching shape of :meth:`LinearRHS.stage_matrices`.  The result has
    shape (m, n), or (m, B, nb) in batch mode.
    """
    g = np.matmul(A_d, y_delayed[..., None])[..., 0]
    return g.sum(axis=1) if several else g
