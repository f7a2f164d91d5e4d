"""Whether the class of a failing run is a result: a twin run from a start moved by round-off.

A failure of the lambda_max protocol ("persistent", "not suppressed", "diverged") is robust where it
sets lambda_max's bracket (``tests/regression/full_points.py``: the verdict is the same under every
round-off perturbation), but *which* failure class a run ends in can hinge on round-off: near the
first failure the closed loop's transient is often chaotic, and W_max/h at the end of the horizon
then moves by O(1) under a 1e-13 change of the model (docs/verdict.md, "The class of a failure").

Rule (:func:`check_class`): the failing run is run again from its start moved by :data:`TWIN_RTOL`
of its largest component, in every component (:func:`twin_state`: a fixed pattern, so a rerun gives
the same twin). The class is **robust** when the twin ends in the same class and its W_max/h at the
end is within :func:`tolerance` (relative) of the run's; else it is **sensitive**: the failure is a
result, its class is not, and the outputs say so.

The tolerance is the resolution of the statistic itself: W_max/h is the largest *sampled* |w| over
the last 10 % of the horizon, and two runs on the same attracting orbit at different phases differ
by up to the peak-sampling error ``1 - cos(pi f dt)`` (f the run's frequency, dt the sample
interval; 2.7e-3 at 231 Hz and 10 kHz). A twin that differs by more ended in another state: the
response has not forgotten its start within the horizon. The tolerance is :data:`SAMPLING_FACTOR`
times that error, at least :data:`CLASS_RTOL`. Measured on the 87 failing evaluations of the 42
brackets of the full Figs. 8 and 10 (both horizons; docs/verdict.md): the relative change spans
1e-14 .. 2.3 with no gap, 16 are sensitive; the largest robust change is 0.69 x its tolerance; the
settled LCO of tests/test_class_check.py changes by 2.4e-7; every class that changed under the
harness's perturbations (matrix noise, renumbered and mirrored meshes) had a twin change 12 to 250
times its tolerance.

A twin that *passes* where the run failed (:attr:`ClassCheck.twin_passes`) says more: that run's
verdict hinges on round-off (the lambda may still fail on another start of its family).

The check costs one closed-loop run; the protocol runs it once per search, on the failing run of
its first failure at the protocol horizon (:func:`panelflutter_cli.stages.lambda_max.find_lambda_max`),
the point whose class every study reports.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from panelflutter_cli.control.suppression import Outcome, RunOutcome

__all__ = ["CLASS_RTOL", "SAMPLING_FACTOR", "TWIN_RTOL", "ClassCheck", "check_class", "failing_run", "tolerance",
           "twin_state"]

#: The twin's start: each component of the state moved by this fraction of the state's largest |component|.
TWIN_RTOL = 1e-12
#: Least tolerance on the relative change of W_max/h at the end between the run and its twin.
CLASS_RTOL = 1e-3
#: The tolerance is at least this many times the peak-sampling resolution of W_max (:func:`tolerance`).
SAMPLING_FACTOR = 2.0
#: Failure classes a run can end in (``"no design"`` has no run).
RUN_FAILURES = frozenset({Outcome.PERSISTENT, Outcome.NOT_SUPPRESSED, Outcome.DIVERGED})


@dataclasses.dataclass(frozen=True)
class ClassCheck:
    """The twin check of one failing run.

    Attributes
    ----------
    ic : str
        The run's initial condition.
    outcome, twin_outcome : Outcome
        Classes of the run and of its twin.
    wmax_after, twin_wmax_after : float
        W_max/h over the last 10 % of each horizon (inf when diverged).
    change : float
        ``|twin_wmax_after - wmax_after| / wmax_after`` (0 when both diverged, inf when one did).
    frequency_hz : float
        The run's frequency over the last 10 % [Hz] (nan when it does not oscillate there).
    dt : float
        The controller's sample interval [s] (the records' spacing).
    """

    ic: str
    outcome: Outcome
    twin_outcome: Outcome
    wmax_after: float
    twin_wmax_after: float
    change: float
    frequency_hz: float = float("nan")
    dt: float = float("nan")

    def __post_init__(self):
        object.__setattr__(self, "outcome", Outcome(self.outcome))
        object.__setattr__(self, "twin_outcome", Outcome(self.twin_outcome))

    @property
    def tolerance(self) -> float:
        """:func:`tolerance` of the run."""
        return tolerance(self.frequency_hz, self.dt)

    @property
    def robust(self) -> bool:
        """Same class and W_max/h at the end within :attr:`tolerance` (module docstring)."""
        return self.twin_outcome == self.outcome and self.change <= self.tolerance

    @property
    def twin_passes(self) -> bool:
        """Whether the twin passes (suppressed or decaying slowly) where the run failed."""
        return self.twin_outcome.passes

    @property
    def label(self) -> str:
        """``"robust"`` or ``"sensitive"``."""
        return "robust" if self.robust else "sensitive"

    def describe(self) -> str:
        """One line for the text outputs."""
        if self.robust:
            return (f"class {self.outcome} robust: a twin run from the start moved by {TWIN_RTOL:g} ends {self.twin_outcome}, "
                    f"W/h within {self.change:.1e} (tolerance {self.tolerance:.1e})")
        tail = ("; the twin passes: this run's verdict hinges on round-off (the lambda may still fail on "
                "another start)" if self.twin_passes else ": the failure is a result, its class is not")
        return (f"class sensitive to round-off: the twin run from the start moved by {TWIN_RTOL:g} ends "
                f"{self.twin_outcome} at W/h {self.twin_wmax_after:.3g} against {self.outcome} at "
                f"{self.wmax_after:.3g} (change {self.change:.2g}, tolerance {self.tolerance:.1e}){tail}")

    def to_dict(self) -> dict:
        """``ic, outcome, twin_outcome, wmax_after, twin_wmax_after, change, frequency_hz, dt, tolerance,
        robust, twin_passes, rule``."""
        return {"ic": self.ic, "outcome": str(self.outcome), "twin_outcome": str(self.twin_outcome),
                "wmax_after": self.wmax_after, "twin_wmax_after": self.twin_wmax_after, "change": self.change,
                "frequency_hz": self.frequency_hz, "dt": self.dt, "tolerance": self.tolerance,
                "robust": self.robust, "twin_passes": self.twin_passes, "rule": rule_text()}

    @classmethod
    def from_dict(cls, d: dict) -> "ClassCheck":
        return cls(d["ic"], d["outcome"], d["twin_outcome"], float(d["wmax_after"]), float(d["twin_wmax_after"]),
                   float(d["change"]), float(d.get("frequency_hz", float("nan"))), float(d.get("dt", float("nan"))))


def tolerance(frequency_hz: float, dt: float) -> float:
    """The largest relative change of W_max/h at the end of a robust class: :data:`CLASS_RTOL`, or
    :data:`SAMPLING_FACTOR` x the peak-sampling resolution ``1 - cos(pi f dt)`` of W_max (the most a
    sampled peak of a sinusoid of frequency ``f`` falls below the true one) where that is larger: two
    runs on the same orbit at different phases differ by up to that much."""
    res = 1.0 - math.cos(math.pi * frequency_hz * dt) if math.isfinite(frequency_hz) and math.isfinite(dt) else 0.0
    return max(CLASS_RTOL, SAMPLING_FACTOR * res)


def rule_text() -> str:
    """The rule as the outputs state it."""
    return (f"robust when a twin run from the start moved by {TWIN_RTOL:g} of its largest component ends in the "
            f"same class with W_max/h at the end within max({CLASS_RTOL:g}, {SAMPLING_FACTOR:g} (1 - cos(pi f dt))) "
            "relative (f the run's frequency, dt the sample interval); else sensitive (the failure is a result, "
            "its class is not)")


def twin_state(x0: np.ndarray) -> np.ndarray:
    """``x0`` with every component moved by :data:`TWIN_RTOL` x max|x0| times a fixed pattern in [-1, 1]
    (``cos(1 + 2.3 k)``, k the component: no symmetry of the mesh or the modes, every family reached)."""
    x0 = np.asarray(x0, float)
    scale = float(np.max(np.abs(x0))) if x0.size else 0.0
    return x0 + TWIN_RTOL * scale * np.cos(1.0 + 2.3 * np.arange(x0.size))


def _change(a: float, b: float) -> float:
    if math.isinf(a) and math.isinf(b):
        return 0.0
    if math.isinf(a) or math.isinf(b):
        return math.inf
    return abs(b - a) / abs(a) if a else (0.0 if b == a else math.inf)


def check_class(run: RunOutcome, twin: RunOutcome, dt: float = float("nan")) -> ClassCheck:
    """The :class:`ClassCheck` of a failing ``run`` and its ``twin`` (same start moved by :func:`twin_state`),
    ``dt`` the sample interval [s]."""
    return ClassCheck(run.ic, run.outcome, twin.outcome, float(run.wmax_after), float(twin.wmax_after),
                      _change(float(run.wmax_after), float(twin.wmax_after)), float(run.frequency_hz), float(dt))


def failing_run(point) -> RunOutcome | None:
    """The run that made a :class:`panelflutter_cli.control.suppression.MapPoint` fail (its last run, when
    that ended in one of :data:`RUN_FAILURES`), else None."""
    runs = getattr(point, "runs", ())
    return runs[-1] if runs and runs[-1].outcome in RUN_FAILURES else None
