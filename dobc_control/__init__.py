"""dobc_control: disturbance-observer-based robust control of uncertain time-delay systems.

A companion to python-control for the design of Theorem 1 (LMI 14) and the simulation of the
resulting closed loop with its true time-varying delay and uncertainty.
"""

__version__ = "0.1.0"

__all__ = ["__version__"]
