"""The dobc-control command: the demo end to end, spec files, and one-line errors."""

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from dobc_control.cli import main
from dobc_control.examples import fighter
from dobc_control.spec import SpecError, load_spec

ROOT = Path(__file__).resolve().parents[1]
FIGHTER_TOML = ROOT / "examples" / "fighter.toml"


def _one_line_error(capsys, pattern):
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0, err
    assert err.startswith("dobc-control: error:")
    assert "Traceback" not in err
    assert pattern in err, err
    return err


@pytest.fixture(scope="module")
def demo_report(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo")
    assert main(["demo", "--out", str(out), "--force", "--quiet"]) == 0
    return out, json.loads((out / "report.json").read_text())


def test_demo_writes_the_papers_figures_and_report(demo_report):
    out, report = demo_report
    for name in (
        "fig1_states.png",
        "fig2_d1_estimate.png",
        "fig3_d2_estimate.png",
        "compensation_comparison.png",
    ):
        assert (out / name).stat().st_size > 10_000
    assert report["certificate"]["feasible"] and report["max_eig"] < 0
    printed = report["paper_printed_certificate"]
    assert not printed["feasible"]
    assert printed["max_eig"] == pytest.approx(4.948, abs=1e-3)
    assert printed["violated_blocks"] == ["Lambda22"]
    assert np.array(report["K"]).shape == (2, 3) and np.array(report["L"]).shape == (3, 3)
    analysis = report["analysis"]
    # (14) is delay-independent: its certificate rules out any finite constant-delay margin.
    assert analysis["delay_margin"] == "inf" and analysis["spectral_abscissa"] < 0
    # (14) holds at the plant's own uncertainty (scale 1) and rate 0.5, so the margins exceed them.
    assert analysis["uncertainty_margin"]["value"] >= 1.0
    assert analysis["delay_rate_margin"]["value"] >= 0.5


def _refuse_constant(name):
    raise ValueError(f"report.json holds the non-JSON token {name}")


def test_report_is_strict_json_with_the_documented_encoding(demo_report):
    """RFC 8259 has no NaN or Infinity; infinities are strings, complex numbers [re, im]."""
    out, _ = demo_report
    report = json.loads((out / "report.json").read_text(), parse_constant=_refuse_constant)
    assert report["analysis"]["delay_margin"] == "inf"  # the delay-independent certificate
    observer = np.array(report["observer_eigenvalues"])
    assert observer.shape == (3, 2)  # three eigenvalues as [re, im]
    W_LBV = np.array(report["L"]) @ fighter.B @ fighter.exosystem().V + fighter.exosystem().W
    expected = np.sort_complex(np.linalg.eigvals(W_LBV))
    np.testing.assert_allclose(observer[:, 0] + 1j * observer[:, 1], expected, atol=1e-9)


def test_strict_json_encoder_on_every_kind_of_number(tmp_path):
    from dobc_control.cli import _write_json

    path = tmp_path / "r.json"
    values = {
        "a": np.float64(np.inf),
        "b": [-np.inf, float("nan"), 1.5],
        "c": 2 - 3j,
        "d": np.array([1, 2]),
        "e": (np.int64(3), True, None),
    }
    _write_json(path, values)
    back = json.loads(path.read_text(), parse_constant=_refuse_constant)
    assert back == {
        "a": "inf",
        "b": ["-inf", "nan", 1.5],
        "c": [2.0, -3.0],
        "d": [1, 2],
        "e": [3, True, None],
    }


def test_progress_bar_is_silent_when_stderr_is_not_a_terminal(tmp_path, capsys):
    """tqdm's convention (disable=None): no bar on a pipe or a file, with or without --quiet."""
    spec = tmp_path / "spec.toml"
    spec.write_text(BASE)
    assert main(["design", str(spec), "--out", str(tmp_path / "out")]) == 0
    assert capsys.readouterr().err == ""


def test_progress_bar_shows_on_a_terminal_unless_quiet(monkeypatch, capsys):
    from dobc_control.cli import _progress

    monkeypatch.setattr(sys.stderr, "isatty", lambda: True, raising=False)
    with _progress(2, quiet=False) as step:
        step("one")
        step("two")
    assert "two" in capsys.readouterr().err
    with _progress(2, quiet=True) as step:
        step("one")
    assert capsys.readouterr().err == ""


def test_demo_shows_the_compensation_removes_the_steady_state_error(demo_report):
    _, report = demo_report
    sse = report["steady_state_error"]
    assert max(sse["dobc"]) < 1e-6
    assert max(sse["paper_printed_gains"]) < 1e-6
    # With u = K x only, the harmonic disturbance leaves a persistent error.
    assert max(sse["without_compensation"]) > 1e-3
    assert max(report["final_estimation_error"]) < 1e-6


def test_demo_refuses_a_non_empty_folder(tmp_path, capsys):
    (tmp_path / "keep.txt").write_text("mine")
    assert main(["demo", "--out", str(tmp_path), "--quiet"]) == 2
    _one_line_error(capsys, "is not empty; give --force")
    assert (tmp_path / "keep.txt").read_text() == "mine"


def test_fighter_toml_is_the_papers_example():
    spec = load_spec(FIGHTER_TOML)
    plant = fighter.plant()
    for key in ("A", "B", "Ad", "Dunc", "E1", "E2"):
        np.testing.assert_array_equal(getattr(spec.plant, key), getattr(plant, key))
    np.testing.assert_array_equal(spec.exo.W, fighter.W)
    np.testing.assert_array_equal(spec.exo.V, fighter.V)
    for t in (0.0, 0.3, 2.0):
        assert spec.plant.delay(t) == pytest.approx(plant.delay(t))
        np.testing.assert_allclose(spec.plant.F(t), plant.F(t), atol=1e-15)
    assert spec.simulation["T"] == 20.0
    np.testing.assert_allclose(spec.simulation["xi0"], fighter.XI0)


def test_design_command_on_the_shipped_spec(tmp_path, capsys):
    assert main(["design", str(FIGHTER_TOML), "--out", str(tmp_path / "r"), "--quiet"]) == 0
    report = json.loads((tmp_path / "r" / "report.json").read_text())
    assert report["certificate"]["feasible"]
    assert max(report["steady_state_error"]["dobc"]) < 1e-6
    assert "max eig of (14)" in capsys.readouterr().out


BASE = """
[plant]
A = [[-1, 0], [0, -2]]
B = [[1], [1]]
tau_max = 1.0
tau_rate = 0.5
[exosystem]
kind = "constant"
"""


@pytest.mark.parametrize(
    ("text", "pattern"),
    [
        ("[plant\nA = 1", "is not valid TOML"),
        (BASE.replace("A = [[-1, 0], [0, -2]]", "A = [[-1, 0], [0]]"), "plant.A is ragged"),
        (
            BASE.replace("A = [[-1, 0], [0, -2]]", 'A = [[-1, "a"], [0, -2]]'),
            "plant.A must hold numbers only",
        ),
        (BASE.replace("B = [[1], [1]]\n", ""), "missing field plant.B"),
        (BASE.replace("tau_rate = 0.5", "tau_rate = 1.0"), "tau_rate must satisfy"),
        (BASE.replace('kind = "constant"', 'kind = "chirp"'), "exosystem.kind must be"),
        (BASE + "[design]\nalpha = [1, 1]\n", "design.alpha must be four positive"),
        (BASE + "[design]\ncolour = 1\n", "unknown field design.colour"),
        (BASE + "[design]\nmethod = 1\n", "design.method must be a string"),
        (BASE + '[design]\nmethod = "lyapunov"\n', "design.method must be one of"),
        (BASE + "[design]\nscalars = [1, -1]\n", "design.scalars must be two positive"),
        (BASE + '[design]\nunknown_rate = "yes"\n', "design.unknown_rate must be true or false"),
        (BASE + "[design]\ngain_bound = -1.0\n", "design.gain_bound must be a number > 0"),
        (BASE + "[simulation]\nT = 5\n", "missing field simulation.x0"),
        (
            BASE + '[simulation]\nx0 = [0, 0]\nxi0 = [0]\ndelay = { kind = "exec", code = "1" }\n',
            "simulation.delay.kind must be",
        ),
        (BASE.replace('[exosystem]\nkind = "constant"\n', ""), "missing table [exosystem]"),
        # Fields the chosen form of [exosystem] ignores are refused, not dropped.
        (
            BASE + "W = [[0]]\nV = [[1]]\n",
            "exosystem.V is not used with kind = 'constant' (its fields: kind, outputs)",
        ),
        (
            BASE.replace('"constant"', '"harmonic"\nomega = 2.0\nconstant = true'),
            "exosystem.constant is not used with kind = 'harmonic'",
        ),
        (
            BASE.replace('kind = "constant"', "W = [[0]]\nV = [[1]]\nomega = 2.0"),
            "exosystem.omega is not used with W and V (no kind)",
        ),
        (
            BASE.replace('"constant"', '"harmonics"\nomegas = [1.0]\nconstant = "no"'),
            "exosystem.constant must be true or false",
        ),
        (BASE + "outputs = 1.5\n", "exosystem.outputs must be a positive integer"),
        (BASE.replace('"constant"', "[1]"), "exosystem.kind must be"),
    ],
)
def test_bad_specs_give_one_line_and_status_2(tmp_path, capsys, text, pattern):
    spec = tmp_path / "spec.toml"
    spec.write_text(text)
    assert main(["design", str(spec), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    _one_line_error(capsys, pattern)
    assert not (tmp_path / "out").exists()


def test_infeasible_spec_is_reported_not_raised(tmp_path, capsys):
    text = BASE.replace("A = [[-1, 0], [0, -2]]", "A = [[1, 0], [0, -2]]").replace(
        "B = [[1], [1]]", "B = [[0], [1]]"
    )
    spec = tmp_path / "spec.toml"
    spec.write_text(text)
    assert main(["design", str(spec), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    _one_line_error(capsys, "LMI (14) is infeasible")


def test_binary_spec_file_is_named(tmp_path, capsys):
    spec = tmp_path / "spec.toml"
    spec.write_bytes(b"\x89PNG\r\n\x1a\n\x00\xff\xfe")
    assert main(["design", str(spec), "--quiet"]) == 2
    _one_line_error(capsys, f"{spec} is not a text file")


def test_missing_spec_file(tmp_path, capsys):
    assert main(["design", str(tmp_path / "nope.toml"), "--quiet"]) == 2
    _one_line_error(capsys, "cannot read")
    with pytest.raises(SpecError, match="cannot read"):
        load_spec(tmp_path / "nope.toml")


def test_spec_forms_of_exosystem_delay_and_uncertainty():
    """Every closed form of the spec maps onto the Python object it names."""
    from dobc_control.spec import parse_spec

    def document(exo, sim=None):
        doc = {
            "plant": {
                "A": [[-1.0, 0.0], [0.0, -2.0]],
                "B": [[1.0], [1.0]],
                "Dunc": [[1.0, 0.0], [0.0, 1.0]],
                "E1": [[0.1, 0.0], [0.0, 0.1]],
                "tau_max": 1.0,
                "tau_rate": 0.5,
                "states": ["p", "v"],
            },
            "exosystem": exo,
        }
        if sim is not None:
            doc["simulation"] = {"x0": [0.1, 0.0], "xi0": [0.1, 0.0], **sim}
        return doc

    harmonic = parse_spec(document({"kind": "harmonic", "omega": 2.0}))
    np.testing.assert_array_equal(harmonic.exo.W, [[0, 2], [-2, 0]])
    assert harmonic.plant.state_labels == ["p", "v"]
    several = parse_spec(document({"kind": "harmonics", "omegas": [1.0, 3.0], "constant": True}))
    assert several.exo.nstates == 5
    sim = parse_spec(
        document(
            {"kind": "harmonic", "omega": 2.0},
            {
                "T": 3.0,
                "rtol": 1e-7,
                "delay": {"kind": "constant", "value": 0.4},
                "uncertainty": {"kind": "constant", "F": [[0.5, 0.0], [0.0, -0.5]]},
            },
        )
    )
    assert sim.plant.delay(2.0) == 0.4 and sim.simulation["rtol"] == 1e-7
    np.testing.assert_array_equal(sim.plant.F(1.0), [[0.5, 0.0], [0.0, -0.5]])
    zero = parse_spec(
        document({"kind": "constant"}, {"uncertainty": {"kind": "zero"}, "xi0": [0.1]})
    )
    assert zero.plant.F is None


@pytest.mark.parametrize(
    ("extra", "pattern"),
    [
        ({"delay": {"kind": "sinusoid", "mean": 0.5, "amplitude": 0.6}}, "mean - |amplitude|"),
        ({"delay": {"kind": "constant"}}, "missing field simulation.delay.value"),
        ({"uncertainty": {"kind": "constant", "F": [[2.0]]}}, "spectral norm"),
        ({"uncertainty": {"kind": "diagonal"}}, "missing field simulation.uncertainty.amplitudes"),
        ({"uncertainty": "big"}, "must be a table with a kind"),
        ({"rtol": -1.0}, "simulation.rtol must be positive"),
        ({"T": -2.0}, "simulation.T must be positive"),
        ({"d0": [0.0]}, "give simulation.xi0 or simulation.d0, not both"),
    ],
)
def test_spec_simulation_errors_name_the_field(extra, pattern):
    from dobc_control.spec import parse_spec

    doc = {
        "plant": {
            "A": [[-1.0]],
            "B": [[1.0]],
            "Dunc": [[1.0]],
            "E1": [[0.1]],
            "tau_max": 1.0,
            "tau_rate": 0.5,
        },
        "exosystem": {"kind": "constant"},
        "simulation": {"x0": [0.0], "xi0": [0.1], **extra},
    }
    with pytest.raises(SpecError, match=pattern):
        parse_spec(doc)


def test_spec_feeds_design_and_simulate_directly():
    import dobc_control as dc

    spec = load_spec(FIGHTER_TOML)
    design = dc.dobc_design(spec.plant, spec.exo, **spec.design)
    resp = dc.simulate(spec.plant, spec.exo, design, **{**spec.simulation, "T": 2.0})
    assert resp.success and resp.time[-1] == 2.0


def test_spec_observer_decay_is_auto_a_number_or_refused():
    """design.observer_decay: "auto" (dobc_design's default), a number, or a one-line refusal."""
    from dobc_control.spec import SpecError, parse_spec

    def document(design):
        return {
            "plant": {"A": [[-1.0]], "B": [[1.0]], "tau_max": 1.0, "tau_rate": 0.5},
            "exosystem": {"kind": "constant"},
            "design": design,
        }

    assert parse_spec(document({"observer_decay": "auto"})).design["observer_decay"] == "auto"
    assert parse_spec(document({"observer_decay": 0.5})).design["observer_decay"] == 0.5
    assert "observer_decay" not in parse_spec(document({})).design
    with pytest.raises(SpecError, match=r"design\.observer_decay"):
        parse_spec(document({"observer_decay": "fast"}))


def test_design_command_runs_the_delay_dependent_synthesis(tmp_path, capsys):
    """[design] method = "delay-dependent" with its options reaches dobc_design: the report's
    certificate is (S11)'s, and the design keeps the gain bound asked for."""
    spec = tmp_path / "spec.toml"
    spec.write_text(
        BASE
        + '[design]\nmethod = "delay-dependent"\nscalars = [1.0, 1.0]\ngain_bound = 20.0\n'
        + "decay_rate = 0.05\nobserver_decay = 0.0\n"
    )
    import dobc_control as dc
    from dobc_control.spec import load_spec

    parsed = load_spec(spec)
    assert parsed.design["method"] == "delay-dependent"
    assert parsed.design["scalars"] == (1.0, 1.0)
    design = dc.dobc_design(parsed.plant, parsed.exo, **parsed.design)
    assert design.report.feasible and np.linalg.norm(design.K, 2) <= 20.0 * (1 + 1e-9)
    assert main(["design", str(spec), "--out", str(tmp_path / "r"), "--quiet"]) == 0
    report = json.loads((tmp_path / "r" / "report.json").read_text())
    assert report["certificate"]["feasible"]


# -- what the trial hit (issue 18, item 8) ---------------------------------------------------


@pytest.mark.parametrize(
    ("extra", "pattern"),
    [
        ("x0 = [0.1, 0.0, 0.0]\nxi0 = [0.1]\n", "simulation.x0 must have 2 entries"),
        ("x0 = [0.1, 0.0]\nxi0 = [0.1, 0.2]\n", "simulation.xi0 must have 1 entries"),
        ("x0 = [0.1, 0.0]\nd0 = [0.1, 0.2]\n", "simulation.d0 must have 1 entries"),
        ("x0 = [0.1, 0.0]\nxi0 = [0.1]\ndhat0 = [0.0, 0.0]\n", "simulation.dhat0 must have 1"),
        ('x0 = [0.1, 0.0]\nxi0 = [0.1]\ndelay = { kind = "constant", value = 2.0 }\n', "tau"),
    ],
)
def test_the_whole_spec_is_checked_before_any_solve(tmp_path, capsys, monkeypatch, extra, pattern):
    """A wrong x0 length was found only after the design (32 s on the trial's plant)."""
    import dobc_control.cli as cli

    def no_design(*args, **kwargs):
        raise AssertionError("dobc_design ran before the spec was checked")

    monkeypatch.setattr(cli, "dobc_design", no_design)
    spec = tmp_path / "spec.toml"
    spec.write_text(BASE + "[simulation]\n" + extra)
    assert main(["design", str(spec), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = _one_line_error(capsys, pattern)
    assert err.startswith("dobc-control: error: spec:")


def test_a_latin1_spec_names_the_byte_and_its_offset(tmp_path, capsys):
    spec = tmp_path / "spec.toml"
    text = BASE.replace("[plant]", "# caf\u00e9\n[plant]")
    spec.write_bytes(text.encode("latin-1"))
    offset = text.index("\u00e9")
    assert main(["design", str(spec), "--quiet"]) == 2
    _one_line_error(capsys, f"the byte 0xE9 at offset {offset} is not")


def test_a_negative_observer_decay_names_the_spec_field(tmp_path, capsys):
    spec = tmp_path / "spec.toml"
    spec.write_text(BASE + "[design]\nobserver_decay = -0.5\n")
    assert main(["design", str(spec), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    _one_line_error(capsys, "spec: design.observer_decay must be 'auto' or a decay rate >= 0")


def test_report_holds_what_is_certified_and_says_when_a_margin_is_the_cap(tmp_path, capsys):
    """A stable plant with a small uncertainty: (14) still holds at 100 times it, the
    search's cap s_max = 100 (so that margin is the cap, and says so), while the rate margin
    stops below 1, which (2) excludes."""
    spec = tmp_path / "spec.toml"
    spec.write_text(
        BASE.replace("tau_rate = 0.5", "tau_rate = 0.5\nDunc = [[1], [0]]\nE1 = [[0.01, 0]]")
        + "[design]\nalpha = [1, 1, 1, 1]\nobserver_decay = 0.0\ngain_bound = 50.0\n"
    )
    assert main(["design", str(spec), "--out", str(tmp_path / "r"), "--quiet"]) == 0
    report = json.loads((tmp_path / "r" / "report.json").read_text())
    assert report["certified_tau_max"] == "inf"  # Theorem 1 is delay-independent
    assert report["certified_tau_rate"] == 0.5
    assert report["decay_rate"] == 0.0 and report["gain_bound"] == 50.0
    shown = capsys.readouterr().out
    assert "any delay, d tau/dt <= 0.5, decay rate 0, ||K|| <= 50" in shown
    scale, rate = (report["analysis"][k] for k in ("uncertainty_margin", "delay_rate_margin"))
    assert scale["cap_reached"] and scale["value"] == 100.0 and scale["bracket"][1] == "inf"
    assert "uncertainty scale margin of (14)  >= 100 (the search's cap" in shown
    assert not rate["cap_reached"] and rate["value"] < 1.0
    line = next(row for row in shown.splitlines() if row.startswith("tau_rate margin"))
    assert "cap" not in line


def test_spec_cost_objective_reaches_the_report_and_bounds_the_simulated_cost(tmp_path):
    """[design] objective = "cost" with Q and R: report.json carries the certified bounds, and
    the cost J measured on the simulated run (F = 0 here, a constant delay) stays below the
    bound for the run's x0; the exosystem is inactive (xi0 = 0) so the cost is the state's."""
    spec = tmp_path / "cost.toml"
    spec.write_text(
        BASE
        + '[design]\nobjective = "cost"\nQ = [[2, 0], [0, 1]]\nR = [[0.5]]\n'
        + "observer_decay = 0.5\n"
        + "[simulation]\nT = 15.0\nx0 = [1.0, -0.5]\nxi0 = [0.0]\ndhat0 = [0.0]\n"
    )
    import dobc_control as dc
    from dobc_control.spec import load_spec

    parsed = load_spec(spec)
    assert parsed.options[0].objective == "cost"
    np.testing.assert_array_equal(parsed.options[0].Q, [[2.0, 0.0], [0.0, 1.0]])
    assert main(["design", str(spec), "--out", str(tmp_path / "r"), "--quiet"]) == 0
    report = json.loads((tmp_path / "r" / "report.json").read_text())
    assert report["expected_cost"] > 0 and report["cost_bound_x0"] > 0
    design = dc.dobc_design(parsed.plant, parsed.exo, **parsed.design)
    K = np.asarray(report["K"])
    resp = dc.simulate(parsed.plant, parsed.exo, design, **parsed.simulation)
    x = np.asarray(resp.outputs)[:2]
    stage = np.einsum("it,ij,jt->t", x, np.diag([2.0, 1.0]), x)
    stage += 0.5 * np.sum((K @ x) ** 2, axis=0)
    measured = np.trapezoid(stage, resp.time)
    assert 0 < measured <= report["cost_bound_x0"]
