"""Canonical JSON of a case and the digests of its sections that feed the artifact cache keys."""
from __future__ import annotations

import hashlib
import json
from typing import Sequence

from panelflutter_cli.case.schema import Case

# Here rather than with the cache (cache.py) because it reads only a Case; a store/ package holding
# the cache keys may take it over later (panelflutter_cli.case re-exports it either way).


def case_to_dict(case: Case) -> dict:
    """Plain JSON-able dict of the case (aliases as in the case file, tuples as lists)."""
    return json.loads(json.dumps(case.model_dump(mode="json", by_alias=True)))


def section_digest(case: Case, sections: Sequence[str]) -> str:
    """sha256 (hex) of the canonical JSON of the named top-level sections."""
    full = case_to_dict(case)
    missing = [s for s in sections if s not in full]
    if missing:
        raise KeyError(f"unknown case sections {missing}")
    blob = json.dumps({s: full[s] for s in sections}, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(blob.encode()).hexdigest()
