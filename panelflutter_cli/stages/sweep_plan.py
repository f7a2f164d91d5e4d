"""Yaw-sweep planning and point results: the tasks of a sweep and what each task's artifact holds.

A sweep is a list of :class:`Task` points: one ``base`` task per yaw (flutter boundary and the
harmonic-balance LCO curve of the case as given) and one ``lmax`` task per (yaw, configuration)
(the lambda_max search with the configuration as ``piezo.patches``).
"""
from __future__ import annotations

import dataclasses
import json

import numpy as np

from panelflutter_cli.case.digest import case_to_dict
from panelflutter_cli.case.schema import Case
from panelflutter_cli.case.validate import validate_case
from panelflutter_cli.control.suppression import SuppressionMap


@dataclasses.dataclass(frozen=True)
class Task:
    """One point of the sweep.

    Attributes
    ----------
    index : int
        Position in the sweep (results are sorted by it).
    kind : {"base", "lmax"}
    yaw_deg : float
        Flow yaw angle [deg].
    configuration : str or None
        Configuration name (``lmax`` tasks).
    case : dict
        The point's case as a plain mapping (validated again by the worker).
    key : str
        Content key of the point artifact.
    """

    index: int
    kind: str
    yaw_deg: float
    configuration: str | None
    case: dict
    key: str

    def label(self) -> str:
        """``yaw 15 deg opt0`` or ``yaw 15 deg base``."""
        return f"yaw {self.yaw_deg:g} deg {self.configuration or 'base'}"


@dataclasses.dataclass(frozen=True)
class BasePoint:
    """Artifact of a ``base`` task: flutter boundary and the converged harmonic-balance LCO points.

    Attributes
    ----------
    task : str
        :meth:`Task.label`.
    lambda_cr, flutter_frequency_hz : float
    flutter_modes : list of [m, n]
    message : str
        ``ok`` or why the LCO curve is empty.
    lco_lambda, lco_wmax_over_h, lco_frequency_hz : ndarray, shape (k,)
        Converged LCO points: lambda, W_max/h, frequency [Hz].
    """

    task: str
    lambda_cr: float
    flutter_frequency_hz: float
    flutter_modes: list
    message: str
    lco_lambda: np.ndarray
    lco_wmax_over_h: np.ndarray
    lco_frequency_hz: np.ndarray

    def summary(self) -> dict:
        return {"lambda_cr": self.lambda_cr, "flutter_frequency_hz": self.flutter_frequency_hz,
                "flutter_modes": self.flutter_modes, "message": self.message}

    def datasets(self) -> dict:
        return {k: getattr(self, k) for k in ("lco_lambda", "lco_wmax_over_h", "lco_frequency_hz")}

    def to_h5(self):
        return self.datasets(), {"summary": json.dumps(self.summary()), "task": self.task}, None

    def headline(self) -> dict:
        """``flutter cache ls`` numbers."""
        return {"task": self.task, "lambda_cr": self.lambda_cr}

    @classmethod
    def from_h5(cls, ds, attrs) -> "BasePoint":
        s = json.loads(attrs["summary"])
        return cls(attrs["task"], s["lambda_cr"], s["flutter_frequency_hz"], s["flutter_modes"], s["message"],
                   ds["lco_lambda"], ds["lco_wmax_over_h"], ds["lco_frequency_hz"])


#: Summary entries of an ``lmax`` point (besides ``n_simulations``), the fields of
#: :meth:`panelflutter_cli.stages.lambda_max.LambdaMaxResult.to_dict` of those names.
LMAX_SUMMARY = ("lambda_max", "lambda_cr", "bracket", "grid_bracket", "monotone_ok", "message", "protocol",
                "lambda_suppressed_max", "first_failure", "first_failure_outcome", "first_failure_class", "counts", "recheck",
                "slow_decay", "suppression_map")


@dataclasses.dataclass(frozen=True)
class LmaxPoint:
    """Artifact of an ``lmax`` task: the lambda_max search of one configuration at one yaw.

    Attributes
    ----------
    task : str
        :meth:`Task.label`.
    summary_ : dict
        The protocol's summary (:data:`LMAX_SUMMARY` and ``n_simulations``, the closed-loop runs;
        ``message`` says why it failed, if it did; ``suppression_map`` as in
        :meth:`panelflutter_cli.control.suppression.SuppressionMap.to_json`).
    lam, suppressed, wmax_after : ndarray, shape (k,)
        Every evaluated lambda in evaluation order, whether it passed and its W_max/h at the end.
    smap : SuppressionMap
        The suppression map (datasets ``map_*`` of the artifact).
    """

    task: str
    summary_: dict
    lam: np.ndarray
    suppressed: np.ndarray
    wmax_after: np.ndarray
    smap: SuppressionMap

    def summary(self) -> dict:
        return dict(self.summary_)

    def datasets(self) -> dict:
        return {"lam": self.lam, "suppressed": self.suppressed, "wmax_after": self.wmax_after, **self.smap.datasets()}

    def to_h5(self):
        return self.datasets(), {"summary": json.dumps(self.summary_, default=float), "task": self.task,
                                 "map_codes": SuppressionMap.code_table()}, None

    def headline(self) -> dict:
        """``flutter cache ls`` numbers."""
        s = self.summary_
        return {"task": self.task, "lambda_max": s.get("lambda_max"),
                "lambda_suppressed_max": s.get("lambda_suppressed_max")}

    @classmethod
    def from_h5(cls, ds, attrs) -> "LmaxPoint | None":
        if "map_lambda" not in ds:
            return None
        return cls(attrs["task"], json.loads(attrs["summary"]), ds["lam"], ds["suppressed"], ds["wmax_after"],
                   SuppressionMap.from_datasets(ds))


def configurations(case: Case) -> dict[str, list[dict]]:
    """``sweep.configurations`` as name -> list of ``{"name", "cells"}`` (empty when not given)."""
    confs = case.sweep.configurations or {}
    return {name: [{"name": p.name, "cells": list(p.cells)} for p in patches] for name, patches in confs.items()}


def with_configurations(case: Case, confs: dict, yaw_deg=None) -> Case:
    """The case with ``sweep.configurations`` set (name -> list of {name, cells}, or a dict with a
    ``"patches"`` entry as :func:`panelflutter_cli.placement.configure.optimal_configurations` returns it)
    and, if given, ``sweep.yaw_deg``."""
    d = case_to_dict(case)
    d["sweep"]["configurations"] = {n: [{"name": p["name"], "cells": list(p["cells"])}
                                        for p in (c["patches"] if isinstance(c, dict) else c)]
                                    for n, c in confs.items()}
    if yaw_deg is not None:
        d["sweep"]["yaw_deg"] = [float(y) for y in yaw_deg]
    return validate_case(d, source="sweep configurations")


def point_case(case: Case, yaw_deg: float, patches: list[dict] | None = None) -> Case:
    """The case at ``yaw_deg``, with ``patches`` (list of {name, cells}) replacing ``piezo.patches``.

    With a new configuration every patch acts and senses unless ``control.actuators`` /
    ``sensors.patches`` name patches that all exist in it; ``sensors.kind: displacement`` is kept.
    """
    d = case_to_dict(case)
    d["aero"]["yaw_deg"] = float(yaw_deg)
    if patches is not None:
        d["piezo"]["patches"] = [dict(p) for p in patches]
        names = {p["name"] for p in patches}
        if d["control"].get("actuators") is not None and not set(d["control"]["actuators"]) <= names:
            d["control"]["actuators"] = None
        if d["sensors"].get("patches") is not None and not set(d["sensors"]["patches"]) <= names:
            d["sensors"]["patches"] = None
    return validate_case(d, source=f"sweep point (yaw {yaw_deg:g} deg)")


def dispatch_order(tasks: list[Task]) -> list[Task]:
    """The order in which tasks are handed to the workers: the likely longest first, so that no
    long task starts last and runs alone (results are collected by task index whatever the order).

    Cost proxy: lambda_max searches before the base points, and among them the configurations with
    more patches first (more actuators suppress to higher lambda: more grid points to evaluate; the
    grouped searches of Fig. 8 took 250-330 s against 40-150 s for the two-patch ones).
    """
    def cost(t: Task):
        patches = t.case.get("piezo", {}).get("patches")
        n = len(patches) if isinstance(patches, (list, tuple)) else 0
        return (t.kind != "lmax", -n, t.index)

    return sorted(tasks, key=cost)
