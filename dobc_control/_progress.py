"""A tqdm bar over LMI solves, shown only on a terminal (tqdm's ``disable=None``), or nothing.

The design's searches (the scalars, the automatic observer decay) and the H-infinity scale
search count their solves on it. A nested bar (a design inside :func:`~dobc_control.max_delay`,
say) clears itself when done (tqdm's ``leave=None``: only a top-level bar stays); the line that
stays of a top-level bar is its log, the number of solves made.
"""

from __future__ import annotations

from typing import Any

__all__ = ["SolveBar"]


class SolveBar:
    """Counts LMI solves; a tqdm bar when tqdm is installed and the output is a terminal."""

    def __init__(self, description: str, total: int | None = None) -> None:
        self.solves = 0
        self.bar: Any = None
        try:
            from tqdm.auto import tqdm
        except ImportError:
            return
        self.bar = tqdm(total=total, desc=description, unit="solve", leave=None, disable=None)

    def tick(self, count: int = 1) -> None:
        self.solves += count
        if self.bar is not None:
            if self.bar.total is not None and self.bar.n + count > self.bar.total:
                self.bar.total = self.bar.n + count
            self.bar.update(count)

    def __enter__(self) -> SolveBar:
        return self

    def __exit__(self, *exc: object) -> None:
        if self.bar is not None:
            self.bar.total = self.bar.n
            self.bar.set_postfix(lmi_solves=self.solves, refresh=False)
            self.bar.refresh()
            self.bar.close()
