"""Stage glue shared by the subcommands: cached construction of the modal model."""
from __future__ import annotations

import importlib
import logging
import time
from pathlib import Path

from panelflutter_cli.store.artifacts import load_modal, save_modal
from panelflutter_cli.budget import check_build_budget
from panelflutter_cli.store.cache import artifact_key, artifact_path
from panelflutter_cli.case.digest import case_to_dict, section_digest
from panelflutter_cli.case.schema import Case
from panelflutter_cli.rom.model import ModalModel

log = logging.getLogger(__name__)

#: Builds estimated above this many bytes (about a 30 x 30 mesh) announce themselves on stderr.
LOUD_BUILD_BYTES = 0.3e9

#: Case sections the modal model depends on (aero and the analyses do not change it).
MODAL_SECTIONS = ("panel", "materials", "mesh", "modes", "damping", "piezo")


def modal_key(case: Case) -> str:
    """Content key of the modal artifact of ``case``."""
    return artifact_key("modal", {"sections": section_digest(case, list(MODAL_SECTIONS))})


def build_modal(case: Case) -> tuple[ModalModel, dict]:
    """Call ``panelflutter_cli.rom.build.build_modal_model(case)`` (imported lazily)."""
    builder = importlib.import_module("panelflutter_cli.rom.build")
    return builder.build_modal_model(case)


def load_or_build_modal(case: Case, cache_dir: Path | None, no_cache: bool = False):
    """Reuse the cached modal model of ``case`` or build and store it.

    Parameters
    ----------
    case : Case
    cache_dir : Path or None
        Cache directory (from :func:`panelflutter_cli.store.cache.cache_dir`); None disables the cache.
    no_cache : bool
        Neither read nor write the cache.

    Returns
    -------
    model : ModalModel
    path : Path or None
        The artifact (None when the cache is not used).
    cached : bool
        True if the model was read from the cache.
    """
    use_cache = cache_dir is not None and not no_cache
    key = modal_key(case)
    path = artifact_path(cache_dir, "modal", key) if use_cache else None
    if use_cache:
        model = load_modal(path, key)
        if model is not None:
            log.info("modal model read from %s", path)
            return model, path, True
    mn_max = tuple(case.modes.mn_max) if case.modes.mn_max is not None else None   # modes the mesh resolves:
    importlib.import_module("panelflutter_cli.fe.modes").check_request(
        case.mesh.nx, case.mesh.ny, case.panel.boundary, case.modes.count, mn_max, case.modes.n_solve)
    need = check_build_budget(case.mesh.nx, case.mesh.ny, case.modes.count)
    if need > LOUD_BUILD_BYTES:
        log.warning("building the modal model of a %d x %d mesh (about %.1f GB, this can take minutes)",
                    case.mesh.nx, case.mesh.ny, need / 1e9)
    t0 = time.perf_counter()
    model, info = build_modal(case)
    wall = time.perf_counter() - t0
    # Timings go to the log, not into the artifact: the same case must give the same file bytes.
    timings = {k: v for k, v in info.items() if k.endswith("_s")}
    log.info("modal model built in %.2f s %s", wall, timings)
    if use_cache:
        stable = {k: v for k, v in info.items() if k not in timings}
        save_modal(path, model, key, {"case": case_to_dict(case), "build_info": stable})
    return model, path, False
