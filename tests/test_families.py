"""LMI families as types: the registry, the protocol, options refused by a family that does
not use them, the spec and the keywords building equal options, and a family defined here.

The family of this file is delay-free robust state feedback with the disturbance observer: a
single Lyapunov LMI for V = x'P x + e'P2 e with the S-procedure on pi = F E1 x (one scalar
epsilon). It shows that a new family is one class plus one registration, and that the design
goes through the same pipeline: the search, the numpy check, the display and ``simulate``.
Its certificate is checked against an independent truth: the joint error dynamics with the
returned K and L are stable for sampled admissible constant F.
"""

from __future__ import annotations

import ast
import math
import pathlib
import warnings

import numpy as np
import picos
import pytest

import dobc_control as dc
from dobc_control.design import design_options
from dobc_control.lmi import FAMILIES, get_family, register_family
from dobc_control.lmi.core.blocks import matmul, observer_block
from dobc_control.lmi.core.posing import pose_level
from dobc_control.lmi.core.size import sdp_size
from dobc_control.lmi.theorem1.check import implied_gains
from dobc_control.spec import SpecError, parse_spec

# -- a family defined in the test file ------------------------------------------------------


def _blocks(data, eps, X, Y, P2, H):
    """The LMI of the module's docstring, written once for PICOS and numpy unknowns."""
    A, B, V, D, E1 = data.A, data.B, data.V, data.Dunc, data.E1
    closed = matmul(A, X) + matmul(B, Y)
    return {
        (0, 0): closed + closed.T,
        (0, 1): B @ V,
        (0, 2): D,
        (0, 3): matmul(X, E1.T),
        (1, 1): observer_block(data.W, B, V, P2, H),
        (1, 2): matmul(H, D),
        (2, 2): -eps * np.eye(D.shape[1]),
        (3, 3): -np.eye(E1.shape[0]) / eps,
    }


def _numpy_matrix(upper, sizes):
    offsets = np.concatenate([[0], np.cumsum(sizes)])
    M = np.zeros((offsets[-1], offsets[-1]))
    for (i, j), block in upper.items():
        M[offsets[i] : offsets[i + 1], offsets[j] : offsets[j + 1]] = block
        M[offsets[j] : offsets[j + 1], offsets[i] : offsets[i + 1]] = np.transpose(block)
    return 0.5 * (M + M.T)


class _Model:
    def __init__(self, problem, unknowns, level, lmi):
        self.problem, self.unknowns, self.level, self.lmi = problem, unknowns, level, lmi

    def complete(self, values):
        return values


class _Report:
    def __init__(self, M, certificate):
        self.matrix = M
        self.max_eig = float(np.linalg.eigvalsh(M)[-1])
        positive = min(np.linalg.eigvalsh(certificate[k])[0] for k in ("X", "P2"))
        self.positive = {"X, P2": float(positive)}
        self.violated_blocks = [] if self.max_eig < 0 and positive > 0 else ["Lyapunov LMI < 0"]
        self.feasible = not self.violated_blocks
        self.normalised_max_eig = self.max_eig
        self.K, self.L, self.gain_norm, _ = implied_gains(certificate)


class DelayFreeLyapunov:
    """Delay-free robust DOBC by one Lyapunov LMI (no delayed term: Ad = 0, E2 = 0)."""

    name = "test-delay-free"
    lmi = "(L1)"
    title = "delay-free Lyapunov (test)"
    point_name = "scalars"
    point_help = "(epsilon,) > 0"
    point_size = 1
    default_point = "search"
    options = frozenset()

    def __init__(self, data, options):
        self.data, self.options = data, options

    @classmethod
    def covered_delays(cls, plant, unknown_rate):
        if np.any(plant.Ad) or np.any(plant.E2):
            raise ValueError("the test family certifies plants without a delayed term only")
        return math.inf, plant.tau_rate

    @staticmethod
    def check_point(point):
        values = tuple(float(v) for v in point)
        if len(values) != 1 or not values[0] > 0:
            raise ValueError(f"scalars must be (epsilon,) > 0; got {point!r}")
        return values

    def describe(self):
        return "delay-free Lyapunov LMI (test)"

    def _sizes(self):
        n, _, q, p, r = self.data.sizes
        return [n, q, p, r]

    def size(self, *, observer_decay):
        n, m, q, _, _ = self.data.sizes
        shapes = [(n, n, True), (q, q, True), (q, n, False), (m, n, False)]
        return sdp_size([sum(self._sizes()), n, q] + [q] * observer_decay, shapes)

    def build(self, point, *, bound, observer_decay, normalised):
        n, m, q, _, _ = self.data.sizes
        X, P2 = picos.SymmetricVariable("X", n), picos.SymmetricVariable("P2", q)
        H, Y = picos.RealVariable("H", (q, n)), picos.RealVariable("Y", (m, n))
        upper = _blocks(self.data, point[0], X, Y, P2, H)
        rows = [
            [upper.get((i, j), upper[(j, i)].T if (j, i) in upper else 0) for j in range(4)]
            for i in range(4)
        ]
        lmi = picos.block(rows)
        unknowns = {"X": X, "P2": P2, "H": H, "Y": Y}
        decay = observer_block(self.data.W, self.data.B, self.data.V, P2, H)
        levelled = [decay + 2 * observer_decay * P2] if observer_decay > 0 else []
        problem, t = pose_level(
            lmi, positives=[X, P2], unknowns=unknowns, bound=bound, levelled=levelled
        )
        return _Model(problem, unknowns, t, lmi)

    def matrix(self, point, certificate):
        c = {k: np.asarray(v, dtype=float) for k, v in certificate.items()}
        upper = _blocks(self.data, point[0], c["X"], c["Y"], c["P2"], c["H"])
        return _numpy_matrix(upper, self._sizes())

    def check(self, point, certificate):
        c = {k: np.asarray(v, dtype=float) for k, v in certificate.items()}
        return _Report(self.matrix(point, c), c)

    def border_rows(self):
        return None


def _plant(**kwargs):
    A = np.array([[0.0, 1.0], [2.0, -1.0]])
    B = np.array([[0.0], [1.0]])
    return dc.UncertainDelaySystem(
        A,
        B,
        Dunc=np.array([[0.0], [1.0]]),
        E1=np.array([[0.3, 0.0]]),
        E2=np.zeros((1, 2)),
        tau_max=1.0,
        tau_rate=0.0,
        **kwargs,
    )


EXO = dc.ExosystemDisturbance.harmonic(1.0)


@pytest.fixture(scope="module")
def registered():
    register_family(DelayFreeLyapunov)
    yield DelayFreeLyapunov
    FAMILIES.pop(DelayFreeLyapunov.name)


def test_a_family_defined_here_designs_through_the_pipeline(registered):
    """The new family, by name and by class: searched, checked with numpy, displayed and
    simulated; its K, L keep the joint error dynamics stable for sampled constant F."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", dc.SlowObserverWarning)
        design = dc.dobc_design(_plant(), EXO, method=registered)
        by_name = dc.dobc_design(_plant(), EXO, method=registered.name, scalars=design.scalars)
    assert design.report.feasible and design.method == registered.name
    assert design.solver["search"]["solves"] >= 3 and len(design.scalars) == 1
    np.testing.assert_allclose(by_name.K, design.K, rtol=1e-6, atol=1e-8)
    assert "delay-free Lyapunov LMI (test)" in str(design) and registered.lmi in str(design)
    # Independent truth: x' = (A + D F E1 + B K) x + B V e, e' = (W + L B V) e + L D F E1 x.
    plant, rng = _plant(), np.random.default_rng(3)
    A, B, D, E1, W, V = plant.A, plant.B, plant.Dunc, plant.E1, EXO.W, EXO.V
    for _ in range(40):
        F = rng.uniform(-1, 1, (1, 1))
        dA = D @ F @ E1
        joint = np.block([[A + dA + B @ design.K, B @ V], [design.L @ dA, W + design.L @ B @ V]])
        assert np.max(np.linalg.eigvals(joint).real) < 0
    resp = dc.simulate(plant, EXO, design, 5.0, x0=[0.1, 0.0], xi0=[0.1, 0.0])
    assert resp.success and np.all(np.isfinite(resp.states))


def test_the_registry_resolves_names_once_and_lists_them():
    assert get_family("theorem1") is FAMILIES["theorem1"]
    assert set(FAMILIES) >= {"theorem1", "delay-dependent"}
    with pytest.raises(ValueError, match=r"'theorem1', 'delay-dependent'.*got 'lyapunov'"):
        dc.dobc_design(_plant(), EXO, method="lyapunov")


def test_a_class_that_is_not_a_family_is_named_with_what_it_lacks():
    class Half:
        name = "half"
        lmi = "(X)"

    with pytest.raises(TypeError, match=r"Half is not an LMI family: it lacks title, point_name"):
        dc.dobc_design(_plant(), EXO, method=Half)
    with pytest.raises(TypeError, match="must be a class"):
        get_family(3)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (
            {"method": "delay-dependent", "alpha": (1, 1, 1, 1)},
            r"alpha=\(1, 1, 1, 1\) needs method='theorem1': the LMI family 'delay-dependent'",
        ),
        ({"scalars": (1.0, 1.0)}, r"scalars=\(1.0, 1.0\) needs method='delay-dependent'"),
    ],
)
def test_an_option_the_family_does_not_use_is_refused(kwargs, match):
    with pytest.raises(ValueError, match=match):
        dc.dobc_design(_plant(), EXO, **kwargs)


def test_the_test_family_refuses_the_options_it_does_not_use(registered):
    with pytest.raises(ValueError, match=r"decay_rate=0.1 needs method=.*'test-delay-free'"):
        dc.dobc_design(_plant(), EXO, method=registered, decay_rate=0.1)
    with pytest.raises(ValueError, match="cannot be bordered"):
        perf = dc.HinfPerformance(Bw=[[0.0], [1.0]], Cz=[[1.0, 0.0]])
        dc.dobc_design(_plant(), EXO, method=registered, scalars=(1.0,), performance=perf)


SPEC = """
[plant]
A = [[0.0, 1.0], [2.0, -1.0]]
B = [[0.0], [1.0]]
tau_max = 1.0
tau_rate = 0.2
[exosystem]
kind = "constant"
[design]
{design}
"""


def test_a_spec_and_the_equivalent_keywords_give_equal_options():
    import tomllib

    text = SPEC.format(
        design='method = "delay-dependent"\nscalars = [1.0, 2.0]\ngain_bound = 20.0\n'
        "decay_rate = 0.05\nobserver_decay = 0.25\nbound = 1000.0"
    )
    spec = parse_spec(tomllib.loads(text))
    keywords = design_options(
        method="delay-dependent",
        scalars=(1.0, 2.0),
        gain_bound=20.0,
        decay_rate=0.05,
        observer_decay=0.25,
        bound=1000.0,
    )
    assert spec.options == keywords
    assert keywords[0].family is FAMILIES["delay-dependent"] and keywords[0].point == (1.0, 2.0)


def test_a_spec_refuses_an_option_its_method_does_not_use():
    import tomllib

    text = SPEC.format(design='method = "delay-dependent"\nalpha = [1, 1, 1, 1]')
    with pytest.raises(SpecError, match=r"spec: design\.alpha=.*needs method='theorem1'"):
        parse_spec(tomllib.loads(text))


def test_no_method_is_compared_with_a_string_outside_the_registry():
    """A family is resolved once (dobc_control.lmi.family): no ``method == "..."`` elsewhere."""
    root = pathlib.Path(dc.__file__).parent
    found = []
    for path in root.rglob("*.py"):
        if path.name == "family.py":
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if not isinstance(node, ast.Compare):
                continue
            names = [node.left, *node.comparators]
            has_method = any(
                (isinstance(x, ast.Name) and x.id == "method")
                or (isinstance(x, ast.Attribute) and x.attr == "method")
                or (isinstance(x, ast.Call) and "method" in ast.unparse(x))
                for x in names
            )
            literal = any(isinstance(x, ast.Constant) and isinstance(x.value, str) for x in names)
            family_name = any(
                isinstance(x, ast.Constant) and x.value in ("theorem1", "delay-dependent")
                for x in names
            )
            if has_method and literal and family_name:
                found.append(f"{path.relative_to(root)}:{node.lineno}")
    assert found == []


def test_moved_names_warn_and_still_work():
    with pytest.warns(DeprecationWarning, match="use dobc_control.lmi.theorem1.CertificateReport"):
        moved = dc.CertificateReport
    assert moved is dc.lmi.theorem1.CertificateReport
    assert "CertificateReport" not in dc.__all__
    with pytest.raises(AttributeError):
        dc.no_such_name  # noqa: B018
