"""Figures of a response: grouped overview, and clear errors for signals the response lacks."""

import control as ct
import matplotlib
import matplotlib.pyplot as plt
import numpy as np
import pytest

import dobc_control as dc
from dobc_control.examples import fighter
from dobc_control.plotting import (
    plot_compensation,
    plot_disturbance_estimate,
    plot_states,
)


@pytest.fixture(scope="module")
def resp():
    plant, exo = fighter.plant(), fighter.exosystem()
    design = dc.ControllerObserver.from_gains(plant, exo, fighter.K_PRINTED, fighter.L_PRINTED)
    return dc.simulate(plant, exo, design, 2.0, x0=fighter.X0, xi0=fighter.XI0)


@pytest.fixture(autouse=True)
def _close_figures():
    matplotlib.use("Agg")
    yield
    plt.close("all")


def _lines(ax):
    return {line.get_label(): line.get_ydata() for line in ax.get_lines()}


def test_grouped_plot_has_a_panel_per_signal_group(resp):
    """The 9-row response: states together, each d[j] with d_hat[j], the control together."""
    for fig in (resp.plot(), dc.plot_response(resp)):
        axes = fig.axes
        assert len(axes) == 4  # x; d[0], d_hat[0]; d[1], d_hat[1]; u
        assert set(_lines(axes[0])) == set(fighter.STATE_NAMES)
        assert set(_lines(axes[1])) == {"d[0]", "d_hat[0]"}
        assert set(_lines(axes[2])) == {"d[1]", "d_hat[1]"}
        assert set(_lines(axes[3])) == {"delta_z1", "delta_z2"}
        # The drawn data are the response's rows, found by name.
        row = resp.output_labels.index("d_hat[1]")
        np.testing.assert_array_equal(_lines(axes[2])["d_hat[1]"], resp.outputs[row])
    assert len(resp.plot(groups=["u"]).axes) == 1
    with pytest.raises(ValueError, match=r"groups must be some of 'x', 'd', 'u'"):
        resp.plot(groups=["y"])
    with pytest.raises(ValueError, match=r"units must give one unit per state \(3\); got 1"):
        resp.plot(units=["rad"])


def test_python_control_plot_stays_available(resp):
    assert ct.time_response_plot(resp) is not None


def test_bad_channel_names_it_and_the_available_ones(resp):
    with pytest.raises(ValueError, match=r"channel must be in 0\.\.1 .*d\[0\]\.\.d\[1\].*got 5"):
        plot_disturbance_estimate(resp, 5)
    with pytest.raises(ValueError, match=r"channel must be an integer"):
        plot_disturbance_estimate(resp, "d[0]")
    with pytest.raises(ValueError, match=r"no signal 'x\[7\]'; its signals are theta, "):
        plot_states(resp, states=["x[7]"])
    assert plt.get_fignums() == []  # refused before a figure was made


def test_figures_find_the_states_when_inputs_are_named(resp):
    """The fighter's inputs are delta_z1, delta_z2: the state figures must not take them."""
    fig = plot_states(resp)
    assert set(_lines(fig.axes[0])) == set(fighter.STATE_NAMES)
    assert len(plot_compensation(resp, resp).axes) == 3


# -- python-control's habits (issue 18, item 9) ----------------------------------------------


@pytest.fixture(scope="module")
def resp_w():
    """The fighter with an unmodelled w(t) through Bw (the first state), measured by z = x[0]."""
    plant, exo = fighter.plant(), fighter.exosystem()
    design = dc.ControllerObserver.from_gains(plant, exo, fighter.K_PRINTED, fighter.L_PRINTED)
    channel = dc.HinfPerformance(Bw=[[1.0], [0.0], [0.0]], Cz=[[1.0, 0.0, 0.0]])
    return dc.simulate(
        plant,
        exo,
        design,
        2.0,
        x0=fighter.X0,
        xi0=fighter.XI0,
        performance=channel,
        w=lambda t: [np.sin(t)],
    )


def test_the_grouped_plot_draws_z_and_w_when_present(resp, resp_w):
    fig = resp_w.plot()
    assert len(fig.axes) == 6  # x; d[0]; d[1]; u; z; w
    np.testing.assert_array_equal(_lines(fig.axes[4])["z[0]"], resp_w.signal("z[0]"))
    np.testing.assert_allclose(_lines(fig.axes[5])["w[0]"], np.sin(resp_w.time))
    assert len(resp_w.plot(groups=["z", "w"]).axes) == 2
    with pytest.raises(ValueError, match=r"groups must be some of 'x', 'd', 'u' \(the"):
        resp.plot(groups=["z"])  # a run without w has no z to draw


def test_plot_takes_python_control_keywords(resp, resp_w):
    """python-control's keywords draw its plot, of u (and w) as inputs and the rest as outputs:
    9 rows = 7 outputs (3 states, d, d_hat) + 2 inputs."""
    both = resp.plot(plot_inputs=True)
    assert isinstance(both, ct.ControlPlot) and both.axes.shape == (9, 1)
    outputs_only = resp.plot(plot_inputs=False)
    assert outputs_only.axes.shape == (7, 1)
    assert resp.plot(plot_outputs=False).axes.shape == (2, 1)  # the control u only
    assert resp.plot(overlay_signals=True).axes.shape == (2, 1)  # outputs; inputs
    assert resp_w.plot(plot_outputs=False).axes.shape == (3, 1)  # u and w
    # The drawn rows are the response's, by name.
    drawn = outputs_only.axes[0, 0].get_lines()[0].get_ydata()
    np.testing.assert_array_equal(drawn, resp.signal("theta"))
    with pytest.raises(ValueError, match=r"groups and units are the grouped figure's"):
        resp.plot(groups=["x"], plot_inputs=False)


def test_signal_takes_names_groups_and_lists(resp):
    x = resp.signal("x")
    assert x.shape == (3, resp.time.size)
    np.testing.assert_array_equal(resp.signal("theta"), x[0])
    np.testing.assert_array_equal(resp.signal(["d_hat[1]", "theta"])[1], x[0])
    row = resp.output_labels.index("delta_z2")
    np.testing.assert_array_equal(resp.signal("delta_z2"), resp.outputs[row])
    state = resp.state_labels[-1]  # an observer state: a closed-loop state, not an output
    np.testing.assert_array_equal(resp.signal(state), resp.states[-1])
    with pytest.raises(ValueError, match=r"name must be a signal \(theta, .*got 'y\[0\]'"):
        resp.signal("y[0]")
