"""dobc_control: disturbance-observer-based robust control of uncertain time-delay systems.

A companion to python-control for the design of Theorem 1 (LMI 14) and the simulation of the
resulting closed loop with its true time-varying delay and uncertainty.
"""

from .analysis import (
    Campaign,
    CampaignStoreWarning,
    DelayStabilityResult,
    DesignAnalysis,
    HarmonicSteadyState,
    MarginResult,
    MonteCarloResponse,
    RobustFeedback,
    TraceSample,
    analyse_design,
    delay_dependent_stability,
    delay_frequency_response,
    delay_margin,
    delay_rate_margin,
    harmonic_steady_state,
    max_delay,
    monte_carlo,
    open_campaign,
    peak,
    rightmost_roots,
    robust_state_feedback,
    sample_traces,
    settling_time,
    spectral_abscissa,
    stable_delay_intervals,
    steady_state_amplitude,
    steady_state_error,
    uncertainty_margin,
    verify_robust_feedback,
)
from .dde import DDEResult, LinearRHS, solve_dde
from .design import ControllerObserver, dobc_design, verify_certificate
from .exceptions import DesignError, InfeasibleLMIError, SlowObserverWarning
from .lmi.certificate import CertificateReport
from .lmi.delay_dependent_dobc_check import DelayDependentReport
from .performance import HinfPerformance, InactiveChannelWarning
from .plotting import plot_response
from .realisation import RealisationChecker, RealisationError, RealisationWarning
from .simulate import ClosedLoop, ClosedLoopResponse, ClosedLoopRHS, closed_loop, simulate
from .systems import ExosystemDisturbance, ExosystemWarning, UncertainDelaySystem

__version__ = "0.1.0"

__all__ = [
    "Campaign",
    "CampaignStoreWarning",
    "CertificateReport",
    "ClosedLoop",
    "ClosedLoopRHS",
    "ClosedLoopResponse",
    "ControllerObserver",
    "DDEResult",
    "DelayDependentReport",
    "DelayStabilityResult",
    "DesignAnalysis",
    "DesignError",
    "ExosystemDisturbance",
    "ExosystemWarning",
    "HarmonicSteadyState",
    "HinfPerformance",
    "InactiveChannelWarning",
    "InfeasibleLMIError",
    "LinearRHS",
    "MarginResult",
    "MonteCarloResponse",
    "RealisationChecker",
    "RealisationError",
    "RealisationWarning",
    "RobustFeedback",
    "SlowObserverWarning",
    "TraceSample",
    "UncertainDelaySystem",
    "__version__",
    "analyse_design",
    "closed_loop",
    "delay_dependent_stability",
    "delay_frequency_response",
    "delay_margin",
    "delay_rate_margin",
    "dobc_design",
    "harmonic_steady_state",
    "max_delay",
    "monte_carlo",
    "open_campaign",
    "peak",
    "plot_response",
    "rightmost_roots",
    "robust_state_feedback",
    "sample_traces",
    "settling_time",
    "simulate",
    "solve_dde",
    "spectral_abscissa",
    "stable_delay_intervals",
    "steady_state_amplitude",
    "steady_state_error",
    "uncertainty_margin",
    "verify_certificate",
    "verify_robust_feedback",
]
