"""Case-file fragments of placement configurations: YAML keys, ``--set`` items, the fragment file.

A configuration (:mod:`panelflutter_cli.placement.configure`) sets three case keys:
``piezo.patches`` (its patches), ``control.actuators`` (their names) and, for self-sensing
configurations, ``sensors.kind: charge`` with ``sensors.patches``. Every text here is written by
``yaml.safe_dump`` from plain data, so it loads back through the case loader as the same keys.
"""
from __future__ import annotations

from collections.abc import Sequence

import yaml


def _patches(configuration: dict) -> list[dict]:
    """The patch list as plain data: ``[{"name": str, "cells": [int, ...]}]``."""
    return [{"name": str(p["name"]), "cells": [int(c) for c in p["cells"]]} for p in configuration["patches"]]


def case_keys(configuration: dict) -> dict:
    """The case keys a configuration sets, as a nested mapping.

    Returns
    -------
    dict
        ``{"piezo": {"patches"}, "control": {"actuators"}}`` plus
        ``{"sensors": {"kind": "charge", "patches"}}`` when the configuration has sensors.
    """
    keys = {"piezo": {"patches": _patches(configuration)},
            "control": {"actuators": [str(n) for n in configuration["actuators"]]}}
    if configuration.get("sensors") is not None:
        keys["sensors"] = {"kind": "charge", "patches": [str(n) for n in configuration["sensors"]]}
    return keys


def _block(data: dict) -> str:
    """Block-style YAML, lists of scalars in flow style on one line, keys in insertion order."""
    return yaml.safe_dump(data, default_flow_style=None, sort_keys=False, width=float("inf"))


def _flow(value) -> str:
    """One-line flow-style YAML of a value (a ``--set`` value; a plain scalar without the
    document-end marker ``...`` that ``yaml.safe_dump`` appends to it)."""
    text = yaml.safe_dump(value, default_flow_style=True, sort_keys=False, width=float("inf"))
    return text.removesuffix("...\n").strip()


def config_fragment(configuration: dict) -> str:
    """YAML for ``piezo.patches``, ``control.actuators`` and ``sensors.patches`` of a configuration.

    Merge the keys into a case (``piezo.v_max`` and the other keys stay), or pass them as
    ``--set`` items (:func:`fragment_overrides`).
    """
    return _block(case_keys(configuration))


def fragment_overrides(configuration: dict) -> list[str]:
    """The configuration as ``--set KEY=VALUE`` items (values in YAML flow style)."""
    return [f"{section}.{key}={_flow(value)}" for section, keys in case_keys(configuration).items()
            for key, value in keys.items()]


def sweep_fragment(configs: dict) -> str:
    """YAML of ``sweep.configurations`` (name -> patch list) for several configurations."""
    return _block({"sweep": {"configurations": {str(name): _patches(conf) for name, conf in configs.items()}}})


def case_fragment(name: str, lam: float, yaw_deg: Sequence[float], n_elements: int, configs: dict) -> str:
    """The placement fragment file: header comments, the grouped configuration, the sweep section.

    Parameters
    ----------
    name : str
        Case name.
    lam : float
        Placement lambda (``placement.lambda``).
    yaw_deg : sequence of float
        Yaw angles [deg] of the placement.
    n_elements : int
        Cells per rectangle (``placement.n_elements``).
    configs : dict
        Configuration name -> configuration, with ``"grouped"``
        (:func:`panelflutter_cli.placement.configure.configurations`).

    Returns
    -------
    str
        One YAML document: ``piezo``, ``control``, ``sensors`` of ``grouped`` and
        ``sweep.configurations`` of every configuration, after comment lines giving the grouped
        configuration as ``--set`` items.
    """
    grouped = configs["grouped"]
    head = [f"# flutter place {name}: placement at lambda = {lam:g}, "
            f"yaw {', '.join(f'{y:g}' for y in yaw_deg)} deg, {n_elements} cells per rectangle.",
            "# Merge these keys into the case (piezo.v_max and other keys stay), or pass the grouped",
            "# configuration as --set items:"]
    head += [f"#   --set '{o}'" for o in fragment_overrides(grouped)]
    return "\n".join(head) + "\n" + config_fragment(grouped) + sweep_fragment(configs)
