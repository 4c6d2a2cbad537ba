"""Searches whose evaluations run in parallel rounds on a :class:`concurrent.futures.Executor`.

The searches of the package (the alpha search of Remark 2, the margins of (14), max_delay) spend
their time in LMI solves. This module runs the solves of one round at once on any executor (a
process pool, a thread pool, Dask's ``client.get_executor()``) or, with no executor, one after
another in the calling process. It holds the two searches so run: :func:`compass_search`, which
speculates along the serial search's own path and so returns the serial result exactly, and
:func:`k_section`, which replaces a bisection. It knows nothing of control: the caller sends a
picklable function and picklable arguments (numpy arrays, records of them, numbers), and each
worker builds its own problem from them.

Process pools and fork: Clarabel starts a pool of native solver threads (Rust's rayon, for its
faer factorisation) at the first solve large enough to use it, and never stops it. A process
forked after that inherits the pool's state but not its threads, and its first parallel
factorisation waits for them forever (both workers asleep in a futex wait). Linux's default
start method is fork, so a ``ProcessPoolExecutor()`` made after a serial search in the same
process hangs. :func:`process_pool` makes a pool that cannot (forkserver or spawn), and the
searches warn (:class:`ForkedSolverThreadsWarning`) when given a forking pool after native
threads have started.
"""

from __future__ import annotations

import functools
import math
import multiprocessing
import os
import threading
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import Executor, ProcessPoolExecutor
from dataclasses import dataclass, field, replace
from typing import Any, Generic, TypeVar

from .exceptions import warn_user

__all__ = [
    "CompassResult",
    "ForkedSolverThreadsWarning",
    "Section",
    "check_executor",
    "compass_search",
    "evaluate_round",
    "executor_width",
    "k_section",
    "process_pool",
]

Result = TypeVar("Result")
Point = tuple[float, ...]
Direction = tuple[int, float]


class ForkedSolverThreadsWarning(RuntimeWarning):
    """A process pool that forks was given after native (solver) threads started: it may hang."""


def _native_threads() -> int:
    """Threads of this process that Python did not start (0 where /proc is not available)."""
    try:
        total = len(os.listdir("/proc/self/task"))
    except OSError:
        return 0
    return total - threading.active_count()


# BLAS and OpenMP start their threads when numpy is imported (before this module) and are
# fork-safe; threads beyond these are the solver's.
_NATIVE_AT_IMPORT = _native_threads()


def process_pool(max_workers: int | None = None) -> ProcessPoolExecutor:
    """A :class:`~concurrent.futures.ProcessPoolExecutor` whose workers do not fork this process.

    The ``forkserver`` start method where the platform has it (Linux, macOS), else ``spawn``.
    The fork server is a fresh process that imports this package once (no solver has run in
    it, so it holds no solver threads) and forks the workers from there, so they start fast and
    are safe after any number of solves here. Use it for the ``executor`` of the searches and of
    :func:`~dobc_control.monte_carlo`.

    Parameters
    ----------
    max_workers : int, optional
        Number of worker processes (default: the number of cores).

    Returns
    -------
    ProcessPoolExecutor

    Examples
    --------
    >>> from dobc_control.parallel import process_pool
    >>> with process_pool(2) as pool:
    ...     list(pool.map(abs, [-1, 2]))
    [1, 2]
    """
    if "forkserver" in multiprocessing.get_all_start_methods():
        context = multiprocessing.get_context("forkserver")
        context.set_forkserver_preload(["dobc_control"])
    else:
        context = multiprocessing.get_context("spawn")
    return ProcessPoolExecutor(max_workers=max_workers, mp_context=context)


def warn_if_fork_unsafe(executor: Executor | None) -> None:
    """Warn when `executor` is a process pool that forks and native threads have started.

    A fork then copies the solver's thread pool without its threads, and the worker's first
    parallel solve waits for them forever. The warning names the remedies.
    """
    if not isinstance(executor, ProcessPoolExecutor):
        return
    context = getattr(executor, "_mp_context", None)
    method = context.get_start_method() if context is not None else None
    if method != "fork" or _native_threads() <= _NATIVE_AT_IMPORT:
        return
    warn_user(
        "executor is a ProcessPoolExecutor that forks this process, and native solver threads "
        "are already running here (Clarabel's thread pool, started by an earlier solve): the "
        "forked workers inherit the pool without its threads and can hang in their first "
        "solve. Make the pool with dobc_control.parallel.process_pool(workers), or with "
        "ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context('forkserver')), "
        "or keep the solver single-threaded with solver_options={'max_threads': 1}",
        ForkedSolverThreadsWarning,
    )


def check_executor(executor: Any, name: str = "executor") -> Executor | None:
    """`executor` itself if it is None or a :class:`concurrent.futures.Executor`, else a ValueError.

    Parameters
    ----------
    executor : object
        The argument to check.
    name : str
        How the error names the argument.
    """
    if executor is None or isinstance(executor, Executor):
        return executor
    raise ValueError(
        f"{name} must be a concurrent.futures.Executor (for example a ProcessPoolExecutor, a "
        f"ThreadPoolExecutor or Dask's client.get_executor()) or None; got "
        f"{type(executor).__name__}"
    )


def executor_width(executor: Executor | None) -> int:
    """How many evaluations a round sends to `executor`: its number of workers.

    1 without an executor. A process or thread pool reports its ``max_workers``; a Dask
    executor the threads of its client's workers; any other executor is taken to have as many
    workers as the machine has cores (:func:`os.cpu_count`).
    """
    if executor is None:
        return 1
    workers = getattr(executor, "_max_workers", None)
    if isinstance(workers, int) and workers > 0:
        return workers
    client = getattr(executor, "_client", None)
    if client is not None and hasattr(client, "nthreads"):
        try:
            threads = sum(client.nthreads().values())
        except Exception:  # a client that cannot answer falls back to the core count
            threads = 0
        if threads > 0:
            return threads
    return os.cpu_count() or 1


def evaluate_round(
    function: Callable[..., Result], points: Sequence[Any], executor: Executor | None
) -> list[Result]:
    """``[function(p) for p in points]``, in that order, the calls run on `executor` at once.

    Without an executor the calls run here, one after another. With one, `function` and the
    points are sent to the workers, so both must pickle for a process pool or Dask.
    """
    if executor is None:
        return [function(point) for point in points]
    warn_if_fork_unsafe(executor)
    futures = [executor.submit(function, point) for point in points]
    return [future.result() for future in futures]


@dataclass
class Section(Generic[Result]):
    """The bracket of a k-section on a monotone test: passed at `lo`, not beyond `hi`.

    Attributes
    ----------
    lo, hi : float
        The test passed at lo (unless ``lo_passed`` is False). At hi it failed (``hi_failed``),
        or hi is the end of the range.
    lo_result : object
        The evaluation at lo.
    lo_passed : bool
        Whether the test passed at the range's low end (when not, the search stopped there).
    hi_failed : bool
        Whether the test was evaluated at hi and failed.
    evaluations : list of (float, object)
        Every point evaluated and its result, in the order of evaluation.
    rounds : int
        Number of rounds (each one call of :func:`evaluate_round`).
    """

    lo: float
    hi: float
    lo_result: Result
    lo_passed: bool = True
    hi_failed: bool = False
    evaluations: list[tuple[float, Result]] = field(default_factory=list)
    rounds: int = 0


def k_section(
    evaluate: Callable[[float], Result],
    passed: Callable[[Result], bool],
    lo: float,
    hi: float,
    *,
    tol: float,
    evaluate_hi: bool,
    executor: Executor | None = None,
    width: int | None = None,
    hint: Callable[[Result], dict[str, Any]] | None = None,
    on_round: Callable[[list[Result]], object] | None = None,
) -> Section[Result]:
    """Find where a monotone test stops passing, `width` points a round, to a bracket of `tol`.

    The test ``passed(evaluate(x))`` is assumed to pass on an interval starting at `lo`. A round
    evaluates `width` interior points that cut the bracket into ``width + 1`` equal parts and
    keeps the part between the last point that passed and the first that failed: a (width + 1)-
    section, which with width 1 is plain bisection. The first round evaluates `lo` (and `hi`
    when `evaluate_hi`) and, when the width leaves room, interior points beside them.

    "Same result" as the serial bisection: both end on a bracket [lo, hi] of width at most
    `tol`, with the test passed at lo and failed at (or ended by) hi. For a monotone test both
    brackets contain the same threshold, so their low ends differ by less than `tol`. When
    ``width + 1`` is a power of two (1, 3, 7 points a round) every point is one of the
    bisection's dyadic points (up to rounding), and the bracket is the bisection's own.

    Parameters
    ----------
    evaluate : callable
        ``evaluate(x) -> result``; sent to the workers of `executor` (picklable for a process
        pool or Dask).
    passed : callable
        ``passed(result) -> bool``, run here.
    lo, hi : float
        The range, lo < hi.
    tol : float
        Bracket width at which to stop, > 0.
    evaluate_hi : bool
        Whether to evaluate hi too (False when hi is excluded, e.g. tau_D = 1 by (2)). When hi
        passes, the search ends there with ``lo == hi`` and ``hi_failed`` False.
    executor : Executor, optional
        Where the points of a round are evaluated; None evaluates them here, in order.
    width : int, optional
        Points a round (default :func:`executor_width`).
    hint : callable, optional
        ``hint(lo_result) -> keywords``: once `lo` is known, every point is evaluated as
        ``evaluate(x, **hint(lo_result))``, from the bracket's low end at the start of its
        round (a warm start from the last point that passed, as a serial bisection has it).
    on_round : callable, optional
        ``on_round(results)`` after each round, here (a progress bar's update).

    Returns
    -------
    Section
    """
    width = executor_width(executor) if width is None else max(int(width), 1)
    evaluations: list[tuple[float, Result]] = []
    section: Section[Result]

    def run(points: list[float]) -> list[Result]:
        function = evaluate
        if hint is not None and section.rounds:
            function = functools.partial(evaluate, **hint(section.lo_result))
        results = evaluate_round(function, points, executor)
        evaluations.extend(zip(points, results, strict=True))
        section.rounds += 1
        if on_round is not None:
            on_round(results)
        return results

    ends = ([lo, hi] if evaluate_hi else [lo])[:width]
    beside = _interior(lo, hi, width - len(ends), tol, width)
    section = Section(lo, hi, None, evaluations=evaluations)  # type: ignore[arg-type]
    results = run([*ends, *beside])
    section.lo_result = results[0]
    if not passed(results[0]):
        section.lo_passed, section.hi = False, lo
        return section
    if evaluate_hi:
        top = results[1] if len(ends) > 1 else run([hi])[0]
        if passed(top):
            section.lo, section.lo_result = hi, top
            return section
        section.hi_failed = True
    _narrow(section, beside, results[len(ends) :], passed)
    while section.hi - section.lo > tol:
        points = _interior(section.lo, section.hi, width, tol, width)
        _narrow(section, points, run(points), passed)
    return section


def _interior(lo: float, hi: float, count: int, tol: float, width: int) -> list[float]:
    """At most `count` points cutting [lo, hi] into equal parts: no more than reach `tol`.

    With ``width + 1`` a power of two the number of parts stays a power of two, so that every
    point is a dyadic point of the bisection.
    """
    if count <= 0 or hi - lo <= tol:
        return []
    needed = max(math.ceil((hi - lo) / tol - 1e-9), 2)
    parts = min(count + 1, needed)
    if (width + 1) & width == 0:
        parts = min(1 << (count + 1).bit_length() - 1, 1 << (needed - 1).bit_length())
    return [lo + (hi - lo) * j / parts for j in range(1, parts)]


def _narrow(
    section: Section[Result],
    points: Sequence[float],
    results: Sequence[Result],
    passed: Callable[[Result], bool],
) -> None:
    """Keep the part of the bracket between the last point that passed and the first that failed."""
    for point, result in zip(points, results, strict=True):
        if passed(result):
            section.lo, section.lo_result = point, result
        else:
            section.hi, section.hi_failed = point, True
            return


# -- compass search ------------------------------------------------------------------------------


@dataclass
class CompassResult(Generic[Result]):
    """The end of a :func:`compass_search`.

    Attributes
    ----------
    point : tuple of float
        The best point found.
    result : object
        Its evaluation.
    evaluations : dict
        Every point evaluated and its result, in the order of evaluation (the start first).
    rounds : int
        Number of rounds of evaluations.
    """

    point: Point
    result: Result
    evaluations: dict[Point, Result]
    rounds: int


@dataclass(frozen=True)
class _Poll:
    """Where the serial compass search stands: the polls from `current` at `step` onwards, of
    which the first `skip` are done, in the `box`, down to `last_step`."""

    current: Point
    step: float
    directions: tuple[Direction, ...]
    box: tuple[float, float]
    last_step: float
    skip: int = 0

    def next(self) -> tuple[float, int, Point] | None:
        """The next poll (step, direction index, point), or None when the search is over."""
        polls = _poll_order(self.current, self.step, self.directions, self.box, self.last_step)
        for _ in range(self.skip):
            next(polls, None)
        return next(polls, None)

    def after(self, step: float, k: int, point: Point, improved: bool) -> _Poll:
        """The state after polling `point` (direction `k` at `step`)."""
        if not improved:
            return replace(self, skip=self.skip + 1)
        # Opportunistic polling: a successful direction is polled first from the new point.
        order = (self.directions[k], *self.directions[:k], *self.directions[k + 1 :])
        return replace(self, current=point, step=step, directions=order, skip=0)


def compass_search(
    evaluate: Callable[[Point], Result],
    level: Callable[[Result], float],
    start: Point,
    box: tuple[float, float],
    *,
    first_step: float,
    last_step: float,
    executor: Executor | None = None,
    width: int | None = None,
    improvement: float = 1e-9,
) -> CompassResult[Result]:
    """Minimise ``level(evaluate(x))`` by a compass search, `width` evaluations a round.

    The serial search polls the moves of +-step along each coordinate from the current point
    (clipped to the box), moves to the first that lowers the level by more than `improvement`
    and polls its direction first from there, and halves the step when none improves, from
    `first_step` down to `last_step`.

    A round evaluates the next points of the serial search's path that are not yet known,
    guessing that none of them improves (most polls do not: about one in five on the paper's
    example); the serial search is then followed through the known points with the true
    outcomes. A wrong guess only costs evaluations that the serial search would not have made;
    the path, and so the point and result returned, are exactly the serial search's. With
    width 1 (no executor) it is the serial search.

    Parameters
    ----------
    evaluate : callable
        ``evaluate(point) -> result``; sent to the workers of `executor` (picklable for a
        process pool or Dask).
    level : callable
        ``level(result) -> float``, the objective, run here.
    start : tuple of float
        The first point.
    box : (float, float)
        Bounds of every coordinate.
    first_step, last_step : float
        The first and the smallest step.
    executor : Executor, optional
        Where a round's evaluations run; None runs them here, one after another.
    width : int, optional
        Evaluations a round (default :func:`executor_width`).
    improvement : float
        The decrease of the level that counts as an improvement.

    Returns
    -------
    CompassResult
    """
    width = executor_width(executor) if width is None else max(int(width), 1)
    directions = tuple((i, sign) for i in range(len(start)) for sign in (1.0, -1.0))
    state = _Poll(tuple(start), first_step, directions, box, last_step)
    known: dict[Point, Result] = {}
    levels: dict[Point, float] = {}
    rounds = 0
    while True:
        # Until the start is known, the round evaluates it too.
        state, pending = _walk(state, levels, improvement, width - (not levels))
        batch = pending if levels else [state.current, *pending]
        if not batch:
            break
        results = evaluate_round(evaluate, batch, executor)
        rounds += 1
        for point, result in zip(batch, results, strict=True):
            known[point], levels[point] = result, level(result)
    return CompassResult(state.current, known[state.current], known, rounds)


def _walk(
    state: _Poll, levels: dict[Point, float], improvement: float, count: int
) -> tuple[_Poll, list[Point]]:
    """Follow the serial search from `state` through the known polls, with their true outcomes,
    and on past up to `count` unknown ones, guessing that none of them improves.

    Returns the state at the first unknown poll (where the serial search waits for it; the
    state at the end when there is none) and the unknown points met, in order.
    """
    pending: list[Point] = []
    waiting: _Poll | None = None
    while (poll := state.next()) is not None:
        step, k, point = poll
        if point in levels:
            # No guess ever moves the search, so its current point is known (but the start).
            improved = levels[point] < levels.get(state.current, -math.inf) - improvement
        else:
            waiting = waiting or state
            if len(pending) == count:
                break
            if point not in pending:
                pending.append(point)
            improved = False
        state = state.after(step, k, point, improved)
    return waiting or state, pending


def _poll_order(
    current: Point,
    step: float,
    directions: Sequence[Direction],
    box: tuple[float, float],
    last_step: float,
) -> Iterator[tuple[float, int, Point]]:
    """The serial search's polls from `current` if none improves: (step, direction, point).

    Every direction at `step`, then every one at half the step, down to `last_step`; a move
    clipped back onto `current` is skipped.
    """
    while step >= last_step * (1 - 1e-9):
        for k, (i, sign) in enumerate(directions):
            point = list(current)
            point[i] = min(max(point[i] + sign * step, box[0]), box[1])
            candidate = tuple(round(c, 6) for c in point)
            if candidate != current:
                yield step, k, candidate
        step /= 2
