"""Case files: YAML -> validated, frozen :class:`Case` (pydantic v2), with ``--set`` overrides."""
# One concern per module: fields (field types, base model), material_specs (the materials section),
# schema (one model per section, limits, Case), yaml_safe (safe YAML text parsing, line maps),
# loader (reading a case file, load_case), overrides (--set), validate (validate_case, cross-section
# checks), errors (validation messages), digest (canonical JSON and the section digests of cache keys).
from __future__ import annotations

from panelflutter_cli.case.digest import case_to_dict, section_digest
from panelflutter_cli.case.loader import load_case
from panelflutter_cli.case.overrides import apply_overrides
from panelflutter_cli.case.schema import Case
from panelflutter_cli.case.validate import validate_case

__all__ = ["Case", "apply_overrides", "case_to_dict", "load_case", "section_digest", "validate_case"]
