"""The library's own exceptions, and how its warnings reach the user."""

from __future__ import annotations

import os
import sys
import warnings

__all__ = ["DesignError", "InfeasibleLMIError", "ModelTypeError", "SlowObserverWarning"]

_PACKAGE_DIR = os.path.dirname(os.path.abspath(__file__)) + os.sep


def warn_user(message: str, category: type[Warning]) -> None:
    """:func:`warnings.warn` attributed to the first caller outside this package.

    However deep inside the package the warning is raised, its file and line are the user's
    call (a notebook cell, a script), which is what the filters and the shown location mean.
    """
    frame = sys._getframe(1)  # the function that warns; stacklevel 1 would be this one
    level = 2
    while frame is not None and frame.f_code.co_filename.startswith(_PACKAGE_DIR):
        frame = frame.f_back
        level += 1
    warnings.warn(message, category, stacklevel=level)


class DesignError(Exception):
    """A design could not be produced.

    See Also
    --------
    InfeasibleLMIError : the LMI could not be certified.

    Examples
    --------
    Theorem 1's delay-independent (14) cannot hold for a plant that every feedback loses at
    some constant delay:

    >>> import dobc_control as dc
    >>> from dobc_control.examples import bounded_delay
    >>> plant, exo = bounded_delay.plant(), bounded_delay.exosystem()
    >>> try:
    ...     dc.dobc_design(plant, exo, alpha=(1, 1, 1, 1))
    ... except dc.DesignError as error:
    ...     print(type(error).__name__)
    InfeasibleLMIError
    """


class SlowObserverWarning(UserWarning):
    """A design's disturbance observer is much slower than the loop it serves.

    Issued by :func:`~dobc_control.dobc_design` when the slowest mode of W + L B V is more than
    ten times slower than that of the nominal loop A + Ad + B K: the estimate d_hat would lag the
    disturbance long after the state has settled.

    See Also
    --------
    dobc_design : its ``observer_decay`` makes the observer faster.

    Examples
    --------
    (14) alone (``observer_decay=0``) leaves the observer's speed free (see the findings):

    >>> import warnings
    >>> import dobc_control as dc
    >>> from dobc_control.examples import fighter
    >>> with warnings.catch_warnings(record=True) as caught:
    ...     warnings.simplefilter("always")
    ...     design = dc.dobc_design(fighter.plant(), fighter.exosystem(), observer_decay=0)
    >>> any(issubclass(w.category, dc.SlowObserverWarning) for w in caught)
    True
    """


class ModelTypeError(TypeError, ValueError):
    """An argument that must be one of the package's models (plant, exosystem, design) is not.

    A :class:`TypeError`; also a :class:`ValueError`, which earlier versions raised there, so
    that code catching ``ValueError`` keeps working.
    """


class InfeasibleLMIError(DesignError):
    """An LMI ((14), or another of the package's) could not be certified feasible: no gains.

    Raised when the solver's best level t of ``M <= t I`` is not negative, when the solver stops
    without a solution, or when the solution fails the independent numpy check.

    Attributes
    ----------
    status : str
        The solver's status (e.g. ``"Solved"``, ``"MaxIterations"``).
    t : float or None
        The best level t the solver reached (``t < 0`` would certify (14)).
    alpha : tuple of float or None
        The alpha_1..alpha_4 at which (14) was posed.
    reason : str
        What went wrong, in words.
    solves : int or None
        How many LMI solves were spent (a search's count), when known.

    See Also
    --------
    DesignError : its base class.

    Examples
    --------
    >>> import dobc_control as dc
    >>> from dobc_control.examples import bounded_delay
    >>> plant, exo = bounded_delay.plant(), bounded_delay.exosystem()
    >>> try:
    ...     dc.dobc_design(plant, exo, alpha=(1, 1, 1, 1))
    ... except dc.InfeasibleLMIError as error:
    ...     print(error.alpha, error.t is None or error.t >= 0)
    (1.0, 1.0, 1.0, 1.0) True
    """

    def __init__(
        self,
        reason: str,
        *,
        status: str = "",
        t: float | None = None,
        alpha: tuple[float, ...] | None = None,
        solves: int | None = None,
    ) -> None:
        self.reason = reason
        self.solves = solves
        self.status = status
        self.t = t
        self.alpha = alpha
        details = []
        if status:
            details.append(f"solver status {status!r}")
        if t is not None:
            details.append(f"best t = {t:.6g}")
        if alpha is not None:
            details.append("alpha = (" + ", ".join(f"{a:g}" for a in alpha) + ")")
        super().__init__(reason + (f" [{'; '.join(details)}]" if details else ""))

    def __reduce__(self):
        return (_rebuild_infeasible, (self.reason, self.status, self.t, self.alpha, self.solves))


def _rebuild_infeasible(reason, status, t, alpha, solves=None):
    return InfeasibleLMIError(reason, status=status, t=t, alpha=alpha, solves=solves)
