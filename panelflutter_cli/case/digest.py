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
    """sha256 (hex) of the canonical JSON of the named sections: top-level names (``"panel"``) or
    one key of a section (``"aero.lambda_reference"``)."""
    full = case_to_dict(case)
    picked = {}
    for s in sections:
        head, _, key = s.partition(".")
        if head not in full or (key and key not in full[head]):
            raise KeyError(f"unknown case sections {[s]}")
        picked[s] = full[head][key] if key else full[head]
    blob = json.dumps(picked, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(blob.encode()).hexdigest()
