"""dobc_control: disturbance-observer-based robust control of uncertain time-delay systems.

A companion to python-control for the design of Theorem 1 (LMI 14) and the simulation of the
resulting closed loop with its true time-varying delay and uncertainty.
"""

from .design import ControllerObserver, dobc_design, verify_certificate
from .exceptions import DesignError, InfeasibleLMIError
from .lmi.certificate import CertificateReport
from .systems import ExosystemDisturbance, ExosystemWarning, UncertainDelaySystem

__version__ = "0.1.0"

__all__ = [
    "CertificateReport",
    "ControllerObserver",
    "DesignError",
    "ExosystemDisturbance",
    "ExosystemWarning",
    "InfeasibleLMIError",
    "UncertainDelaySystem",
    "__version__",
    "dobc_design",
    "verify_certificate",
]
