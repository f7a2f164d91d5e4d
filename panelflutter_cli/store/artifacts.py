"""HDF5 artifacts: atomic, checksummed writes and verified reads (what a file holds is the stages' business)."""
from __future__ import annotations

import hashlib
import json
import logging
import os
import time
import warnings
from pathlib import Path

import h5py
import numpy as np

from panelflutter_cli.store.atomic import replace_atomically
from panelflutter_cli.store.cache import SCHEMA_VERSION
from panelflutter_cli.store.units import units_of
from panelflutter_cli.errors import CacheDirError
from panelflutter_cli.versions import package_versions

log = logging.getLogger(__name__)
#: Attributes that :func:`write_h5_atomic` sets itself. ``versions`` (JSON of
#: :func:`panelflutter_cli.versions.package_versions`) is informational: it is covered by the checksum
#: like every attribute but is not part of any cache key, so an artifact written by other package
#: versions is still reused. ``links`` (JSON alias -> dataset) is written only with soft links.
RESERVED_ATTRS = ("key", "kind", "schema_version", "checksum", "versions", "links")
#: Test hook: seconds to sleep inside :func:`write_h5_atomic` with the temporary file open and
#: half-finished (used to SIGKILL a writer mid-write in tests/test_cache_faults.py).
WRITE_DELAY_ENV = "FLUTTER_TEST_WRITE_DELAY"
#: A temporary file of an artifact older than this is the leftover of a killed writer and is removed.
STALE_TMP_S = 600.0


class ArtifactWarning(UserWarning):
    """An artifact exists but cannot be trusted (corrupt, stale or foreign); it will be rebuilt."""


def datasets_checksum(datasets: dict[str, np.ndarray]) -> str:
    """sha256 over the sorted dataset names, dtypes, shapes and bytes."""
    h = hashlib.sha256()
    for name in sorted(datasets):
        a = np.ascontiguousarray(datasets[name])
        h.update(f"{name}\0{a.dtype.str}\0{a.shape}\0".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def attrs_digest(attrs: dict) -> str:
    """sha256 of the canonical JSON of every attribute except ``checksum`` (values as read back)."""
    plain = {k: _plain(v) for k, v in attrs.items() if k != "checksum"}
    blob = json.dumps(plain, sort_keys=True, separators=(",", ":"), default=repr)
    return hashlib.sha256(blob.encode()).hexdigest()


def artifact_checksum(datasets: dict[str, np.ndarray], attrs: dict) -> str:
    """Checksum stored in every artifact: the datasets *and* the attributes (JSON summaries live there)."""
    return hashlib.sha256(f"{datasets_checksum(datasets)}:{attrs_digest(attrs)}".encode()).hexdigest()


def write_h5_atomic(path, datasets: dict[str, np.ndarray], attrs: dict, *,
                    key: str | None = None, kind: str | None = None,
                    links: dict[str, str] | None = None,
                    dataset_attrs: dict[str, dict] | None = None) -> Path:
    """Write an HDF5 artifact so that ``path`` is never half-written.

    Parameters
    ----------
    path : path-like
        Destination; its parent must exist.
    datasets : dict of str -> ndarray
        Stored as top-level datasets (numeric or bool arrays).
    attrs : dict
        Scalar or string attributes. Must provide ``key`` and ``kind`` (or pass them as keywords);
        ``schema_version``, ``versions`` (JSON of :func:`~panelflutter_cli.versions.package_versions`,
        informational) and ``checksum`` (over datasets and attributes) are added.
    links : dict of str -> str, optional
        Aliases: ``alias -> dataset name``, stored as HDF5 soft links to the dataset (no copy) and
        recorded in the ``links`` attribute, so :func:`read_h5_verified` rejects a file whose links
        were changed.
    dataset_attrs : dict of str -> dict, optional
        Extra attributes per dataset (e.g. ``patch_names`` of voltage columns). Every dataset also
        gets its ``units`` attribute from :func:`panelflutter_cli.store.units.units_of` when the
        registry knows it. Dataset attributes are descriptive: not covered by the checksum.

    Returns
    -------
    Path
        ``path``.
    """
    path = Path(path)
    attrs = dict(attrs)
    if key is not None:
        attrs["key"] = key
    if kind is not None:
        attrs["kind"] = kind
    for req in ("key", "kind"):
        if req not in attrs:
            raise ValueError(f"write_h5_atomic: attrs must contain {req!r}")
    arrays = {k: np.asarray(v) for k, v in datasets.items()}
    per_dataset = _dataset_attrs(str(attrs["kind"]), arrays, dataset_attrs or {})
    links = dict(sorted((links or {}).items()))
    for alias, target in links.items():
        if alias in arrays or target not in arrays:
            raise ValueError(f"write_h5_atomic: link {alias!r} -> {target!r} must name a dataset "
                             "and must not shadow one")
    attrs["schema_version"] = SCHEMA_VERSION
    attrs["versions"] = json.dumps(package_versions())
    if links:
        attrs["links"] = json.dumps(links)
    else:
        attrs.pop("links", None)
    attrs = {k: _plain(v) for k, v in attrs.items()}
    attrs["checksum"] = artifact_checksum(arrays, attrs)
    _remove_stale_temps(path)
    def failed(exc: OSError) -> CacheDirError:
        return CacheDirError(f"cannot write artifact {path}: {exc.strerror or exc}")

    with replace_atomically(path, failed) as tmp:
        # No object timestamps (track_times=False): the same inputs give the same file bytes.
        with h5py.File(tmp, "w", libver="latest") as f:
            for k, v in arrays.items():
                d = f.create_dataset(k, data=v, track_times=False)
                for ak, av in per_dataset.get(k, {}).items():
                    d.attrs[ak] = av
            for alias, target in links.items():
                f[alias] = h5py.SoftLink(f"/{target}")
            delay = os.environ.get(WRITE_DELAY_ENV)
            if delay:
                f.flush()
                time.sleep(float(delay))
            for k, v in attrs.items():
                f.attrs[k] = v
    return path


def _dataset_attrs(kind: str, arrays: dict, extra: dict[str, dict]) -> dict[str, dict]:
    """``units`` (registry) plus ``extra`` per dataset; lists and dicts stored as JSON strings."""
    unknown = set(extra) - set(arrays)
    if unknown:
        raise ValueError(f"write_h5_atomic: dataset attributes for missing datasets {sorted(unknown)}")
    out = {}
    for name in arrays:
        d = {} if units_of(kind, name) is None else {"units": units_of(kind, name)}
        for k, v in extra.get(name, {}).items():
            d[k] = json.dumps(v) if isinstance(v, (list, tuple, dict)) else v
        out[name] = d
    return out


def _remove_stale_temps(path: Path) -> None:
    """Remove temporary files of ``path`` left by killed writers (older than ``STALE_TMP_S``).

    Younger ones may belong to a concurrent writer and are left alone; no reader ever opens them.
    """
    now = time.time()
    for tmp in path.parent.glob(f".{path.name}.*.tmp"):
        try:
            if now - tmp.stat().st_mtime > STALE_TMP_S:
                tmp.unlink()
                warnings.warn(f"removed stale temporary file {tmp} (left by an interrupted write)",
                              ArtifactWarning, stacklevel=3)
        except OSError:
            pass


def _reject(path: Path, why: str) -> None:
    warnings.warn(f"artifact {path} ignored: {why}; rebuilding it", ArtifactWarning, stacklevel=3)


def read_h5_raw(path) -> tuple[dict, dict, dict]:
    """Datasets, attributes and soft links (alias -> target path) of an HDF5 file as stored, without
    any check (h5py's exceptions propagate)."""
    with h5py.File(path, "r") as f:
        attrs = {k: _plain(v) for k, v in f.attrs.items()}
        datasets, links = {}, {}
        for k in f.keys():
            link = f.get(k, getlink=True)
            if isinstance(link, h5py.SoftLink):
                links[k] = link.path
            elif isinstance(f[k], h5py.Dataset):
                datasets[k] = f[k][()]
    return datasets, attrs, links


def read_h5_verified(path, key: str, kind: str):
    """Read an artifact written by :func:`write_h5_atomic` if it is intact and matches.

    Returns
    -------
    (datasets, attrs) or None
        None (with an :class:`ArtifactWarning`; a log line only when the file is simply missing)
        if the file is missing, unreadable or truncated, of another key, kind or schema version,
        or its checksum does not match, or its soft links differ from its ``links`` attribute.
        The datasets exclude the soft links (aliases).
    """
    path = Path(path)
    if not path.exists():
        log.info("artifact %s not in cache", path)
        return None
    try:
        datasets, attrs, links = read_h5_raw(path)
    except Exception as exc:  # h5py raises OSError, KeyError, RuntimeError on damaged files
        _reject(path, f"unreadable ({type(exc).__name__}: {exc})")
        return None
    for name, want in (("kind", kind), ("key", key), ("schema_version", SCHEMA_VERSION)):
        if attrs.get(name) != want:
            _reject(path, f"{name} is {attrs.get(name)!r}, expected {want!r}")
            return None
    if attrs.get("checksum") != artifact_checksum(datasets, attrs):
        _reject(path, "checksum mismatch (corrupted data or attributes)")
        return None
    try:
        want_links = {a: f"/{t}" for a, t in json.loads(attrs.get("links", "{}")).items()}
    except (TypeError, ValueError, AttributeError):
        want_links = None
    if links != want_links:
        _reject(path, f"soft links {links} differ from the recorded ones {want_links}")
        return None
    return datasets, attrs


def _plain(v):
    if isinstance(v, bytes):
        return v.decode()
    if isinstance(v, np.generic):
        return v.item()
    return v


def dataset_attributes(path) -> dict[str, dict]:
    """Attributes of every dataset of an artifact (no verification): name -> {attribute: value}."""
    with h5py.File(path, "r") as f:
        return {k: {a: _plain(v) for a, v in f[k].attrs.items()} for k in f.keys()
                if isinstance(f.get(k, getlink=True), h5py.HardLink) and isinstance(f[k], h5py.Dataset)}


def load_meta(path) -> dict:
    """The ``meta`` JSON attribute of an artifact (no verification)."""
    with h5py.File(path, "r") as f:
        return json.loads(_plain(f.attrs.get("meta", "{}")))
