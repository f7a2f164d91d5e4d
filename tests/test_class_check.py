"""The twin rule that says whether the class of a failing run is a result (control/class_check.py)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from panelflutter_cli.control.class_check import (CLASS_RTOL, TWIN_RTOL, ClassCheck, check_class, failing_run,
                                                  twin_state)
from panelflutter_cli.control.suppression import Outcome, RunOutcome


def _run(outcome, after, ic="phase0"):
    return RunOutcome(ic, Outcome(outcome), 2.0, after, 50.0, 0.1, float("nan"), 1.0, False, "")


def test_twin_state_moves_every_component_by_round_off_and_is_fixed():
    """Every component moves, zeros included (a family the start does not excite is reached), by at
    most TWIN_RTOL x max|x0|; the pattern is the same on every call (a rerun gives the same twin)."""
    x0 = np.zeros(32)
    x0[:16] = np.linspace(-3.0, 2.0, 16)
    d = twin_state(x0) - x0
    assert np.all(d != 0.0)
    assert np.max(np.abs(d)) <= TWIN_RTOL * 3.0 * (1 + 1e-15)
    assert np.max(np.abs(d)) > 0.9 * TWIN_RTOL * 3.0
    np.testing.assert_array_equal(twin_state(x0), twin_state(x0.copy()))
    np.testing.assert_array_equal(twin_state(np.zeros(4)), np.zeros(4))


@pytest.mark.parametrize("twin, after2, robust", [
    ("persistent", 0.844 * (1 + 1e-9), True),           # a change of the twin's size: robust
    ("persistent", 0.844 * (1 + 10 * CLASS_RTOL), False),  # same class, W/h moved past the margin
    ("not suppressed", 0.844, False),                  # another class: sensitive whatever W/h
])
def test_robust_needs_the_same_class_and_the_same_amplitude(twin, after2, robust):
    c = check_class(_run("persistent", 0.844), _run(twin, after2))
    assert c.robust is robust and c.label == ("robust" if robust else "sensitive")
    assert ("sensitive to round-off" in c.describe()) is not robust
    assert ClassCheck.from_dict(c.to_dict()) == c


def test_diverged_twins_and_infinite_amplitudes():
    both = check_class(_run("diverged", math.inf), _run("diverged", math.inf))
    assert both.robust and both.change == 0.0
    one = check_class(_run("not suppressed", 2.1), _run("diverged", math.inf))
    assert not one.robust and one.change == math.inf


def test_failing_run_is_the_last_run_of_a_failed_point():
    from types import SimpleNamespace
    runs = (_run("suppressed", 1e-7), _run("persistent", 0.5, "phase1"))
    assert failing_run(SimpleNamespace(runs=runs)).ic == "phase1"
    assert failing_run(SimpleNamespace(runs=runs[:1])) is None
    assert failing_run(SimpleNamespace(runs=())) is None


def test_a_settled_lco_of_the_closed_loop_is_a_robust_class():
    """LE/TE patches, LQR/EKF, lambda = 1000 (tests/test_verdict.py): the closed loop ends on the
    y-antisymmetric family's own LCO, an attracting orbit. The twin's start excites that family 1e4
    times above round-off, so it reaches the orbit earlier and ends at another phase of it: the same
    class, with W_max/h over the last 10 % different only by where the 10 kHz samples fall on the
    peaks, at most 1 - cos(pi f dt) (measured: 2.4e-7, f 231 Hz, bound 2.7e-3)."""
    from conftest import CONFIGS
    from panelflutter_cli.case.loader import load_case
    from panelflutter_cli.control.config import Flight
    from panelflutter_cli.control.design import controller_design
    from panelflutter_cli.control.family import twin_check
    from panelflutter_cli.dynamics.open_loop import OpenLoopLCO
    from panelflutter_cli.stages.base import load_or_run
    from panelflutter_cli.stages.lambda_max import evaluate, protocol_config
    from panelflutter_cli.stages.modal import MODAL

    case = load_case(CONFIGS / "isotropic_le_te_patches.yaml", [])
    model = load_or_run(MODAL, case, None)[0].model
    ol, config = OpenLoopLCO(model, 0.0, case.aero.ca), protocol_config(model, case)
    point = evaluate(model, case, 1000.0, ol, config)
    assert point.outcome == Outcome.PERSISTENT
    flight = Flight(1000.0, 0.0, case.aero.ca)
    c = twin_check(model, flight, config, ol.family(1000.0), point, lambda: controller_design(model, flight, config))
    assert c.ic == point.runs[-1].ic and c.robust and c.twin_outcome == Outcome.PERSISTENT
    f = point.runs[-1].frequency_hz
    assert c.change <= 1.0 - math.cos(math.pi * f * config.dt) <= c.tolerance


def test_the_tolerance_is_the_peak_sampling_resolution_with_a_floor():
    """2 (1 - cos(pi f dt)) where that exceeds CLASS_RTOL: 231 Hz at 10 kHz gives 5.3e-3; a run that
    does not oscillate (nan) and a slow one get the floor; a twin that passes is reported as such."""
    from panelflutter_cli.control.class_check import SAMPLING_FACTOR, tolerance
    assert tolerance(231.0, 1e-4) == pytest.approx(SAMPLING_FACTOR * (1 - math.cos(math.pi * 0.0231)), rel=1e-12)
    assert tolerance(float("nan"), 1e-4) == tolerance(10.0, 1e-4) == CLASS_RTOL
    c = check_class(_run("persistent", 0.923), _run("decaying slowly", 0.17), dt=1e-4)
    assert c.twin_passes and "verdict hinges on round-off" in c.describe()
