"""Analysis tools: characteristic roots, stability and delay margins."""

from dobc_control.analysis.roots import (
    delay_margin,
    rightmost_roots,
    spectral_abscissa,
    stable_delay_intervals,
)

__all__ = [
    "delay_margin",
    "rightmost_roots",
    "spectral_abscissa",
    "stable_delay_intervals",
]
