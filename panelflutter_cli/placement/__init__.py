"""Actuator and sensor placement by NFCG / NKFEG (paper sections III.B, IV.C).

* :mod:`~panelflutter_cli.placement.norms`: the gain norms of every patch at one design point;
* :mod:`~panelflutter_cli.placement.layout`: best cells, best rectangles, their ties
  (:data:`TIE_RTOL`) and the grouping of several yaws into one configuration;
* :mod:`~panelflutter_cli.placement.configure`: the all-cells case, the placement per yaw and
  the named configurations ``opt0``, ``opt45``, ``grouped``;
* :mod:`~panelflutter_cli.placement.fragments`: those configurations as case-file YAML and
  ``--set`` items.

The heat maps are drawn by :mod:`panelflutter_cli.plots.placement`.
"""
from panelflutter_cli.placement.configure import (DEFAULT_YAWS, YawPlacement, configurations, is_self_sensing,
                                                  optimal_configurations, place, place_yaw, placement_case,
                                                  single_yaw_configuration)
from panelflutter_cli.placement.fragments import (case_fragment, case_keys, config_fragment, fragment_overrides,
                                                  sweep_fragment)
from panelflutter_cli.placement.layout import (TIE_RTOL, best_cells, best_rectangle, best_rectangle_candidates,
                                               group, rect_cells, rectangle_sums, rectangles, visit_order)
from panelflutter_cli.placement.norms import RE_COND_MAX, GainMaps, check_re, gain_maps, gain_norms

__all__ = [
    "DEFAULT_YAWS", "GainMaps", "RE_COND_MAX", "TIE_RTOL", "YawPlacement", "best_cells", "best_rectangle",
    "best_rectangle_candidates", "case_fragment", "case_keys", "check_re", "config_fragment", "configurations",
    "fragment_overrides", "gain_maps", "gain_norms", "group", "is_self_sensing", "optimal_configurations",
    "place", "place_yaw", "placement_case", "rect_cells", "rectangle_sums", "rectangles",
    "single_yaw_configuration", "sweep_fragment", "visit_order",
]
