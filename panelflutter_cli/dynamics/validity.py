"""Validity range of the von Karman plate model in terms of the LCO amplitude.

The von Karman equations keep the membrane strains to second order in the slopes of w: they
assume moderate rotations, |grad w|^2 << 1. The largest slope of a deflection with peak W is at
least pi W / min(a, b) (the single half-wave (1,1) shape; higher half-wave numbers only steepen
it), so an amplitude whose estimated slope exceeds :data:`SLOPE_VALID` is flagged as beyond the
model's range, and requests beyond :data:`SLOPE_LIMIT` are refused (they are outside any reading of
the model and make continuation unbounded in lambda).
"""
from __future__ import annotations

import math

#: Largest slope [rad] at which an LCO is reported without a validity flag (0.1 rad: slope^2 = 1 %).
SLOPE_VALID = 0.1
#: Largest slope [rad] the analyses are asked to reach (0.3 rad = 17 deg: slope^2 = 9 %).
SLOPE_LIMIT = 0.3


def slope_estimate(wmax_over_h: float, h: float, a: float, b: float) -> float:
    """Lower bound pi W / min(a, b) of the largest slope [rad] of a deflection of peak W = wmax_over_h h."""
    return math.pi * wmax_over_h * h / min(a, b)


def amplitude_at_slope(slope: float, h: float, a: float, b: float) -> float:
    """W_max/h at which :func:`slope_estimate` equals ``slope`` [rad]."""
    return slope * min(a, b) / (math.pi * h)


def valid_amplitude(h: float, a: float, b: float) -> float:
    """W_max/h beyond which results are flagged (``SLOPE_VALID``)."""
    return amplitude_at_slope(SLOPE_VALID, h, a, b)


def amplitude_limit(h: float, a: float, b: float) -> float:
    """W_max/h beyond which amplitudes are refused and continuation stops (``SLOPE_LIMIT``)."""
    return amplitude_at_slope(SLOPE_LIMIT, h, a, b)
