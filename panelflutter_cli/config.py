"""Kept for compatibility: every public name of the case schema, loader and overrides, now in
:mod:`panelflutter_cli.case`, re-exported unchanged (same objects); new code imports from there."""
from __future__ import annotations

from panelflutter_cli.case.digest import case_to_dict, section_digest
from panelflutter_cli.case.fields import (
    NAME_PATTERN, TAG_PREFIX, Int, Name, NonNegReal, PosReal, Real, YawDeg, safe_name,
)
from panelflutter_cli.case.loader import load_case
from panelflutter_cli.case.material_specs import IsotropicSpec, MaterialSpec, OrthotropicSpec, builtin_material_specs
from panelflutter_cli.case.overrides import apply_overrides
from panelflutter_cli.case.schema import (
    MAX_CONTROL_SAMPLES,
    MAX_DURATION_S,
    MAX_MESH_CELLS_PER_SIDE,
    Aero,
    Boundary,
    Case,
    Control,
    Damping,
    EdgeKind,
    LayerSpec,
    Lco,
    Mesh,
    Modes,
    Panel,
    Patch,
    Patches,
    PatchSpec,
    Piezo,
    Placement,
    Ply,
    Point,
    Sensors,
    Simulation,
    Sweep,
)
from panelflutter_cli.case.validate import validate_case
from panelflutter_cli.case.yaml_safe import MAX_CASE_BYTES, MAX_YAML_DEPTH, MAX_YAML_NODES, parse_yaml, yaml_line_map

__all__ = [
    "MAX_CASE_BYTES", "MAX_CONTROL_SAMPLES", "MAX_DURATION_S", "MAX_MESH_CELLS_PER_SIDE", "MAX_YAML_DEPTH",
    "MAX_YAML_NODES", "NAME_PATTERN", "TAG_PREFIX",
    "Aero", "Boundary", "Case", "Control", "Damping", "EdgeKind", "Int", "IsotropicSpec", "LayerSpec", "Lco",
    "MaterialSpec", "Mesh", "Modes", "Name", "NonNegReal", "OrthotropicSpec", "Panel", "Patch", "PatchSpec",
    "Patches", "Piezo", "Placement", "Ply", "Point", "PosReal", "Real", "Sensors", "Simulation", "Sweep", "YawDeg",
    "apply_overrides", "builtin_material_specs", "case_to_dict", "load_case", "parse_yaml", "safe_name",
    "section_digest", "validate_case", "yaml_line_map",
]
