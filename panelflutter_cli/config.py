"""Case files: YAML -> validated, frozen :class:`Case` (pydantic v2), with ``--set`` overrides."""
from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import re
import stat
from pathlib import Path
from typing import Annotated, Any, Literal, Sequence, Union, get_args, get_origin

import yaml
from pydantic import (
    AfterValidator,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Discriminator,
    Field,
    Tag,
    ValidationError,
    ValidationInfo,
    field_validator,
)

from panelflutter_cli.errors import CaseError
from panelflutter_cli.materials import BUILTIN_MATERIALS, Isotropic, Material, Orthotropic, material_kind

_CFG = ConfigDict(extra="forbid", frozen=True, populate_by_name=True)
TAG_PREFIX = "~"  # marks union tags in pydantic error locations (stripped from messages)


def _to_float(v: Any) -> Any:
    """Coerce YAML 1.1 leftovers ('1e4') to float; reject booleans; leave the rest to pydantic."""
    if isinstance(v, bool):
        raise ValueError("must be a real number, not a boolean")
    if isinstance(v, str):
        try:
            return float(v.strip())
        except ValueError:
            raise ValueError(f"must be a real number, got the string {v!r}") from None
    return v


def _to_int(v: Any) -> Any:
    if isinstance(v, bool):
        raise ValueError("must be an integer, not a boolean")
    return v


Real = Annotated[float, BeforeValidator(_to_float), Field(allow_inf_nan=False)]
PosReal = Annotated[Real, Field(gt=0)]
NonNegReal = Annotated[Real, Field(ge=0)]
Int = Annotated[int, BeforeValidator(_to_int)]


def _normalise_yaw(v: float) -> float:
    """Yaw angle in degrees, normalised to [0, 360) (-30 is read as 330)."""
    return float(v % 360.0) + 0.0


#: Flow yaw angle [deg]: finite, within one turn either way, normalised to [0, 360).
YawDeg = Annotated[Real, Field(ge=-360.0, le=360.0), AfterValidator(_normalise_yaw)]

#: Case and patch names: they become parts of file names, so no path separators, no leading dot.
NAME_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9._-]{0,99}$"


def _check_name(v: str) -> str:
    if not re.fullmatch(NAME_PATTERN, v):
        raise ValueError("allowed: 1-100 characters of letters, digits, '.', '_', '-', starting with a "
                         "letter or digit (names become parts of output file names)")
    return v


Name = Annotated[str, AfterValidator(_check_name)]


def safe_name(text: str) -> str:
    """``text`` made a valid :data:`Name` (the default case name comes from the file name)."""
    out = re.sub(r"[^A-Za-z0-9._-]", "_", text).lstrip("._-")[:100]
    return out or "case"


class _Model(BaseModel):
    model_config = _CFG


# ---------------------------------------------------------------------------------- materials
class IsotropicSpec(_Model):
    """Isotropic material entry (``kind: isotropic``); SI units."""

    kind: Literal["isotropic"] = "isotropic"
    E: PosReal
    nu: Annotated[Real, Field(gt=-1.0, lt=0.5)]
    rho: PosReal
    d31: Real = 0.0
    d32: Real = 0.0
    e_max: PosReal | None = None

    def to_material(self) -> Isotropic:
        """The frozen dataclass of this material."""
        return Isotropic(**self.model_dump(exclude={"kind"}))


class OrthotropicSpec(_Model):
    """Orthotropic material entry (``kind: orthotropic``); SI units."""

    kind: Literal["orthotropic"] = "orthotropic"
    E1: PosReal
    E2: PosReal
    G12: PosReal
    G13: PosReal
    G23: PosReal
    nu12: Real
    rho: PosReal
    d31: Real = 0.0
    d32: Real = 0.0
    e_max: PosReal | None = None

    @field_validator("nu12")
    @classmethod
    def _positive_definite(cls, v: float, info: ValidationInfo) -> float:
        e1, e2 = info.data.get("E1"), info.data.get("E2")
        if e1 is not None and e2 is not None and not v * v < e1 / e2:
            raise ValueError(f"must satisfy nu12^2 < E1/E2 = {e1 / e2:.6g}")
        return v

    def to_material(self) -> Orthotropic:
        """The frozen dataclass of this material."""
        return Orthotropic(**self.model_dump(exclude={"kind"}))


def _material_tag(v: Any) -> str | None:
    kind = v.get("kind") if isinstance(v, dict) else getattr(v, "kind", None)
    return TAG_PREFIX + kind if kind in ("isotropic", "orthotropic") else None


MaterialSpec = Annotated[
    Union[
        Annotated[IsotropicSpec, Tag(TAG_PREFIX + "isotropic")],
        Annotated[OrthotropicSpec, Tag(TAG_PREFIX + "orthotropic")],
    ],
    Discriminator(
        _material_tag,
        custom_error_type="material_kind",
        custom_error_message="needs 'kind: isotropic' or 'kind: orthotropic'",
    ),
]


def builtin_material_specs() -> dict[str, dict]:
    """Built-in materials as case-file mappings (the ``materials`` section before merging)."""
    out = {}
    for name, mat in BUILTIN_MATERIALS.items():
        d = {"kind": material_kind(mat), **dataclasses.asdict(mat)}
        out[name] = d
    return out


# ---------------------------------------------------------------------------------- panel
EdgeKind = Literal["clamped", "simply-supported", "free"]


class Boundary(_Model):
    """Edge conditions; ``x0``/``xa`` are the edges x = 0, a and ``y0``/``yb`` the edges y = 0, b."""

    x0: EdgeKind
    xa: EdgeKind
    y0: EdgeKind
    yb: EdgeKind

    def __getitem__(self, edge: str) -> str:
        """Edge kind by name (``boundary['x0']``), so the model can be used as a mapping."""
        if edge not in type(self).model_fields:
            raise KeyError(edge)
        return getattr(self, edge)

    def as_dict(self) -> dict[str, str]:
        """``{x0, xa, y0, yb}`` -> edge kind."""
        return self.model_dump()


def _expand_boundary(v: Any) -> Any:
    if isinstance(v, str):
        if v not in ("simply-supported", "clamped"):
            raise ValueError(
                f"must be 'simply-supported', 'clamped' or a mapping {{x0, xa, y0, yb}}, got {v!r}"
            )
        return {"x0": v, "xa": v, "y0": v, "yb": v}
    return v


class LayerSpec(_Model):
    """One ply, listed bottom to top."""

    material: str
    thickness: PosReal
    angle_deg: Real = 0.0
    voltage_sign: Literal[-1, 1] | None = None

    @field_validator("material")
    @classmethod
    def _known_material(cls, v: str, info: ValidationInfo) -> str:
        known = (info.context or {}).get("material_names")
        if known is not None and v not in known:
            raise ValueError(f"unknown material {v!r}; known: {', '.join(sorted(known))}")
        return v


class Panel(_Model):
    """Panel geometry, edge conditions and lay-up [m]."""

    a: PosReal
    b: PosReal
    boundary: Annotated[Boundary, BeforeValidator(_expand_boundary)]
    layers: Annotated[tuple[LayerSpec, ...], Field(min_length=1)]

    @property
    def h(self) -> float:
        """Total thickness [m]."""
        return float(sum(layer.thickness for layer in self.layers))


#: Bound on nx and ny: keeps ``all-cells`` patch lists and the FE assembly of any valid case finite.
MAX_MESH_CELLS_PER_SIDE = 200


class Mesh(_Model):
    """Structured mesh: ``nx`` x ``ny`` rectangular cells (each split into MIN3 triangles)."""

    nx: Annotated[Int, Field(ge=2, le=MAX_MESH_CELLS_PER_SIDE)] = 10
    ny: Annotated[Int, Field(ge=2, le=MAX_MESH_CELLS_PER_SIDE)] = 10

    @property
    def n_cells(self) -> int:
        """Number of cells ``nx * ny``; cell ``i + nx j`` has i along x, j along y."""
        return self.nx * self.ny


class Modes(_Model):
    """Modal basis selection."""

    count: Annotated[Int, Field(ge=1)] = 16
    mn_max: tuple[Annotated[Int, Field(ge=1)], Annotated[Int, Field(ge=1)]] | None = None
    n_solve: Annotated[Int, Field(ge=1)] | None = None


class Aero(_Model):
    """First-order piston theory parameters."""

    yaw_deg: YawDeg = 0.0
    lam: NonNegReal = Field(0.0, alias="lambda")
    ca: NonNegReal = 0.01


class Damping(_Model):
    """Structural damping."""

    modal_zeta: Annotated[Real, Field(ge=0.0, lt=1.0)] = 0.0


def _cells_in_mesh(v: tuple[int, ...], info: ValidationInfo) -> tuple[int, ...]:
    problems = []
    if len(set(v)) != len(v):
        problems.append("cell indices must be unique")
    n = (info.context or {}).get("n_cells")
    if n is not None:
        bad = sorted({c for c in v if c >= n})
        if bad:
            problems.append(f"cells {bad} outside the mesh; allowed 0..{n - 1} (nx*ny = {n})")
    if problems:
        raise ValueError("; ".join(problems))
    return v


class PatchSpec(_Model):
    """A piezoelectric patch: a named group of mesh cells driven by one voltage."""

    name: Name
    cells: Annotated[tuple[Annotated[Int, Field(ge=0)], ...], Field(min_length=1)]

    _check_cells = field_validator("cells")(_cells_in_mesh)


def _patches_tag(v: Any) -> str:
    return TAG_PREFIX + ("word" if isinstance(v, str) else "list")


def _none_patches(v: Any) -> Any:
    return () if v == "none" or v is None else v


Patches = Annotated[
    Union[
        Annotated[Literal["all-cells"], Tag(TAG_PREFIX + "word")],
        Annotated[tuple[PatchSpec, ...], Tag(TAG_PREFIX + "list")],
    ],
    Discriminator(_patches_tag),
    BeforeValidator(_none_patches),
]


class Piezo(_Model):
    """Piezoelectric patches and their voltage limit."""

    patches: Patches = ()
    v_max: PosReal | None = None


#: Longest simulated time [s] of any time integration (lco.t_end, simulation.duration): at the
#: measured 0.4 s of wall time per simulated second (16 modes, LQR/EKF at 10 kHz) about a minute.
MAX_DURATION_S = 100.0
#: Most controller samples of one closed-loop run (simulation.duration x control.sample_rate_hz):
#: the stored time histories then stay below about 1 GB.
MAX_CONTROL_SAMPLES = 2_000_000


class Lco(_Model):
    """Limit-cycle analysis settings."""

    method: Literal["lum-ntf", "time", "both"] = "lum-ntf"
    lam: Annotated[tuple[NonNegReal, ...], Field(min_length=1)] | None = Field(None, alias="lambda")
    amplitudes: Annotated[tuple[PosReal, ...], Field(min_length=1)] | None = None
    t_end: Annotated[PosReal, Field(le=MAX_DURATION_S)] = 2.0
    rtol: PosReal = 1e-4
    harmonics: Annotated[int, Field(ge=1, le=9)] = 3

    @property
    def amplitude_grid(self) -> tuple[float, ...] | None:
        """``amplitudes``, or 0.1..1.6 step 0.1 when neither lambda nor amplitudes are given."""
        if self.amplitudes is None and self.lam is None:
            return tuple(round(0.1 * k, 10) for k in range(1, 17))
        return self.amplitudes


class Control(_Model):
    """Controller design settings."""

    controller: Literal["none", "lqr", "lqg", "lqr-ekf"] = "none"
    r: PosReal = 1.0
    ekf_linearization: Literal["secant", "jacobian"] = "jacobian"
    design_lambda: NonNegReal | None = None
    sample_rate_hz: PosReal = 10000.0
    actuators: tuple[str, ...] | None = None
    re_scale: PosReal = 1.0


def _point_in_panel(v: tuple[float, float], info: ValidationInfo) -> tuple[float, float]:
    ab = (info.context or {}).get("ab")
    if ab is not None and not (0.0 <= v[0] <= ab[0] and 0.0 <= v[1] <= ab[1]):
        raise ValueError(f"point {list(v)} outside the panel [0, {ab[0]}] x [0, {ab[1]}]")
    return v


Point = Annotated[tuple[Real, Real], AfterValidator(_point_in_panel)]


class Sensors(_Model):
    """Measurements available to the estimator; ``points`` are [x, y] in m."""

    kind: Literal["charge", "displacement"] = "charge"
    points: tuple[Point, ...] = ()
    patches: tuple[str, ...] | None = None


class Simulation(_Model):
    """Closed-loop time simulation."""

    duration: Annotated[PosReal, Field(le=MAX_DURATION_S)] = 0.5
    control_on: NonNegReal = 0.25
    wmax_tol: PosReal = 1e-3
    search_lambda: tuple[PosReal, PosReal] | None = None
    search_tol: PosReal = 10.0


class Placement(_Model):
    """Actuator/sensor placement study."""

    yaw_deg: Annotated[tuple[YawDeg, ...], Field(min_length=1)] = (0.0,)
    lam: PosReal = Field(800.0, alias="lambda")
    n_elements: Annotated[Int, Field(ge=1)] = 12
    re_mode: Literal["diag", "reg", "full"] = "diag"
    group_cover: Annotated[Real, Field(gt=0.0, le=1.0)] = 0.5


class Sweep(_Model):
    """Yaw-angle sweep and its parallel backend."""

    yaw_deg: Annotated[tuple[YawDeg, ...], Field(min_length=1)] = (0.0, 15.0, 30.0, 45.0, 60.0, 75.0, 90.0)
    backend: Literal["loky", "dask"] = "loky"
    scheduler: str | None = None
    configurations: dict[str, tuple[PatchSpec, ...]] | None = None


@dataclasses.dataclass(frozen=True)
class Ply:
    """A resolved ply of the stack.

    Attributes
    ----------
    material : Isotropic or Orthotropic
    material_name : str
    thickness : float
        [m].
    angle_deg : float
        Fibre angle from x [deg].
    z0, z1 : float
        Bottom and top coordinates from the mid-plane [m].
    voltage_sign : int
        +1/-1 for piezoelectric plies, 0 for passive ones.
    """

    material: Material
    material_name: str
    thickness: float
    angle_deg: float
    z0: float
    z1: float
    voltage_sign: int


@dataclasses.dataclass(frozen=True)
class Patch:
    """A resolved patch: ``cells`` indices ``i + nx j`` into the mesh."""

    name: str
    cells: tuple[int, ...]


class Case(_Model):
    """A validated, immutable case (every section of the case file; SI units)."""

    name: Name
    materials: dict[str, MaterialSpec]
    panel: Panel
    mesh: Mesh = Mesh()
    modes: Modes = Modes()
    aero: Aero = Aero()
    damping: Damping = Damping()
    piezo: Piezo = Piezo()
    lco: Lco = Lco()
    control: Control = Control()
    sensors: Sensors = Sensors()
    simulation: Simulation = Simulation()
    placement: Placement = Placement()
    sweep: Sweep = Sweep()

    def material(self, name: str) -> Material:
        """Frozen dataclass of the material called ``name``."""
        return self.materials[name].to_material()

    def plies(self) -> tuple[Ply, ...]:
        """The stack bottom to top with z from the mid-plane and resolved voltage signs."""
        z = -0.5 * self.panel.h
        out = []
        for layer in self.panel.layers:
            mat = self.material(layer.material)
            z0, z1 = z, z + layer.thickness
            sign = 0
            if mat.is_piezo:
                sign = layer.voltage_sign or (-1 if 0.5 * (z0 + z1) < 0.0 else 1)
            out.append(Ply(mat, layer.material, layer.thickness, layer.angle_deg, z0, z1, sign))
            z = z1
        return tuple(out)

    def patches(self) -> tuple[Patch, ...]:
        """Resolved patches (``all-cells`` becomes one patch ``cell<c>`` per cell, c = i + nx*j)."""
        if self.piezo.patches == "all-cells":
            return tuple(Patch(f"cell{c}", (c,)) for c in range(self.mesh.n_cells))
        return tuple(Patch(p.name, tuple(p.cells)) for p in self.piezo.patches)

    def v_max(self) -> float | None:
        """Voltage limit [V]: ``piezo.v_max`` or e_max times the thinnest piezo ply thickness."""
        if self.piezo.v_max is not None:
            return self.piezo.v_max
        limits = [p.material.e_max * p.thickness for p in self.plies()
                  if p.voltage_sign and p.material.e_max is not None]
        return min(limits) if limits else None


# ---------------------------------------------------------------------------------- loading
def yaml_line_map(text: str) -> dict[tuple, int]:
    """1-based line of every mapping key / list item of a YAML document, keyed by its path tuple."""
    try:
        _, root = parse_yaml(text, "<yaml>")
    except CaseError:
        return {}
    return _line_map_of(root)


def _line_map_of(root) -> dict[tuple, int]:
    out: dict[tuple, int] = {}

    def walk(node, path):
        if isinstance(node, yaml.MappingNode):
            for k, v in node.value:
                sub = path + (str(k.value),)
                out[sub] = k.start_mark.line + 1
                walk(v, sub)
        elif isinstance(node, yaml.SequenceNode):
            for i, v in enumerate(node.value):
                out[path + (i,)] = v.start_mark.line + 1
                walk(v, path + (i,))

    if root is not None:
        try:
            walk(root, ())
        except RecursionError:  # line numbers are a courtesy; never fail for them
            return {}
    return out


#: Case files are small; anything larger is refused before it is parsed.
MAX_CASE_BYTES = 1_000_000
#: Bound on the YAML tree after alias expansion (a "billion laughs" file composes to a tiny graph
#: whose expansion would exhaust memory in every later walk of the data).
MAX_YAML_NODES = 100_000
#: Bound on the nesting depth of a case file (real ones need fewer than 10 levels).
MAX_YAML_DEPTH = 64
# libyaml's parser is ~100x faster and caps nesting itself; the pure-Python one is the fallback.
_BaseLoader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


class _CaseLoader(_BaseLoader):
    """Safe loader that rejects duplicate mapping keys (PyYAML silently keeps the last one)."""

    def construct_mapping(self, node, deep=False):
        seen: dict = {}
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=True)
            try:
                if key in seen:
                    raise yaml.constructor.ConstructorError(
                        None, None, f"duplicate key {key!r} (first at line {seen[key]})", key_node.start_mark)
                seen[key] = key_node.start_mark.line + 1
            except TypeError:  # unhashable key: let PyYAML report it
                pass
        return super().construct_mapping(node, deep=deep)


def _expanded_size(root) -> tuple[int, int]:
    """Node count (capped at MAX_YAML_NODES + 1) and depth of the tree with every alias expanded.

    Raises ValueError on a cycle (an alias inside the node it refers to).
    """
    size: dict[int, int] = {}
    depth: dict[int, int] = {}
    active: set[int] = set()
    stack = [(root, False)]
    while stack:
        node, done = stack.pop()
        nid = id(node)
        if done:
            active.discard(nid)
            kids = _children(node)
            size[nid] = min(1 + sum(size[id(k)] for k in kids), MAX_YAML_NODES + 1)
            depth[nid] = 1 + max((depth[id(k)] for k in kids), default=0)
            continue
        if nid in size:
            continue
        if nid in active:
            raise ValueError("an alias refers to a node that contains it (recursive structure)")
        active.add(nid)
        stack.append((node, True))
        stack.extend((k, False) for k in _children(node) if id(k) not in size)
    return size[id(root)], depth[id(root)]


def _children(node) -> list:
    if isinstance(node, yaml.MappingNode):
        return [x for kv in node.value for x in kv]
    if isinstance(node, yaml.SequenceNode):
        return list(node.value)
    return []


def _plain_data(obj: Any) -> Any:
    """JSON-able copy of constructed YAML: string keys (dates, numbers as text), lists, scalars."""
    if isinstance(obj, dict):
        return {k if isinstance(k, str) else (json.dumps(k) if isinstance(k, (int, float, bool)) or k is None
                                              else str(k)): _plain_data(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain_data(v) for v in obj]
    if isinstance(obj, (str, int, float, bool)) or obj is None:
        return obj
    return str(obj)  # dates, timestamps, !!binary bytes, !!set


def parse_yaml(text: str, source: str):
    """Parse one YAML document safely: ``(data, root_node)``.

    Raises
    ------
    CaseError
        On a syntax error, a duplicate key, an alias expansion beyond ``MAX_YAML_NODES`` nodes,
        a recursive alias, nesting too deep for the parser, or an unconstructible value.
    """
    loader = None
    try:
        loader = _CaseLoader(text)
        node = loader.get_single_node()
        if node is None:
            return None, None
        n, levels = _expanded_size(node)
        if n > MAX_YAML_NODES:
            raise CaseError(f"{source}: YAML expands to more than {MAX_YAML_NODES} nodes "
                            f"(aliases/anchors); refusing to load it")
        if levels > MAX_YAML_DEPTH:
            raise CaseError(f"{source}: YAML nesting too deep ({levels} levels; limit {MAX_YAML_DEPTH})")
        return _plain_data(loader.construct_document(node)), node
    except CaseError:
        raise
    except yaml.YAMLError as exc:
        if "exceeded maximum nesting depth" in str(exc):  # libyaml's own limit
            raise CaseError(f"{source}: YAML nesting too deep: {exc}") from None
        raise CaseError(f"{source}: YAML syntax error: {exc}") from None
    except RecursionError:
        raise CaseError(f"{source}: YAML nesting too deep") from None
    except (ValueError, TypeError, OverflowError) as exc:
        raise CaseError(f"{source}: YAML value cannot be read: {exc}") from None
    finally:
        if loader is not None:
            loader.dispose()


def _read_capped(path: Path) -> bytes:
    """Bytes of a regular file, at most ``MAX_CASE_BYTES``; never blocks, never trusts ``stat``.

    FIFOs, devices and sockets are refused (opened non-blocking, so a FIFO without a writer
    cannot hang the read); the size limit is enforced on the bytes read, so a file that grows
    or lies about its size cannot exhaust memory.
    """
    fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0))
    try:
        mode = os.fstat(fd).st_mode
        if stat.S_ISDIR(mode):
            raise IsADirectoryError(21, "Is a directory")
        if not stat.S_ISREG(mode):
            raise CaseError(f"{path}: not a regular file (a pipe, device or socket); "
                            f"give a YAML case file")
        chunks, total = [], 0
        while True:
            chunk = os.read(fd, min(1 << 16, MAX_CASE_BYTES + 1 - total))
            if not chunk:
                break
            chunks.append(chunk)
            total += len(chunk)
            if total > MAX_CASE_BYTES:
                raise CaseError(f"{path}: case file too large (more than {MAX_CASE_BYTES} bytes; "
                                f"limit {MAX_CASE_BYTES})")
        return b"".join(chunks)
    finally:
        os.close(fd)


def _read_yaml(path: Path) -> tuple[dict, dict[tuple, int]]:
    """Data and line map of a case file (size-capped, decoded as UTF-8)."""
    try:
        raw = _read_capped(path)
    except FileNotFoundError:
        raise CaseError(f"{path}: case file not found") from None
    except IsADirectoryError:
        raise CaseError(f"{path}: is a directory, not a case file") from None
    except OSError as exc:
        raise CaseError(f"{path}: cannot read case file ({exc.strerror or exc})") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise CaseError(f"{path}: not a UTF-8 text file (byte {exc.start}: {exc.reason})") from None
    data, node = parse_yaml(text, str(path))
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise CaseError(f"{path}: top level must be a mapping of sections, got {type(data).__name__}")
    return data, _line_map_of(node)


def apply_overrides(data: dict, overrides: Sequence[str], source: str = "--set") -> dict:
    """Apply ``dotted.key=value`` overrides (value parsed by ``yaml.safe_load``) to a copy of data.

    Integer path segments index into lists (``panel.layers.0.thickness=1e-3``); missing
    intermediate mappings are created.
    """
    data = json.loads(json.dumps(data, default=str)) if data else {}
    for item in overrides:
        key, sep, raw = item.partition("=")
        parts = key.strip().split(".")
        if not sep or not key.strip() or any(not p for p in parts):
            raise CaseError(f"{source}: malformed override {item!r}; expected dotted.key=value")
        value = parse_yaml(raw, f"{source}: value of override {item!r}")[0] if raw.strip() else None
        node: Any = data
        for i, part in enumerate(parts[:-1]):
            node = _descend(node, part, parts[i + 1], item, source)
        _assign(node, parts[-1], value, item, source)
    return data


def _descend(node: Any, part: str, nxt: str, item: str, source: str) -> Any:
    if isinstance(node, list):
        idx = _index(node, part, item, source)
        return node[idx]
    if not isinstance(node, dict):
        raise CaseError(f"{source}: override {item!r}: {part!r} is below a scalar value")
    if node.get(part) is None:
        node[part] = {}
    return node[part]


def _assign(node: Any, part: str, value: Any, item: str, source: str) -> None:
    if isinstance(node, list):
        node[_index(node, part, item, source)] = value
    elif isinstance(node, dict):
        node[part] = value
    else:
        raise CaseError(f"{source}: override {item!r}: {part!r} is below a scalar value")


def _index(node: list, part: str, item: str, source: str) -> int:
    try:
        idx = int(part)
        node[idx]
    except (ValueError, IndexError):
        raise CaseError(
            f"{source}: override {item!r}: {part!r} is not an index of a list of length {len(node)}"
        ) from None
    return idx


def _context(data: dict, material_names: set[str]) -> dict:
    """Cross-section facts used by field validators (only those that parse cleanly)."""
    ctx: dict[str, Any] = {"material_names": material_names}
    mesh = data.get("mesh") or {}
    if isinstance(mesh, dict):
        try:
            nx, ny = int(mesh.get("nx", 10)), int(mesh.get("ny", 10))
            if nx >= 2 and ny >= 2:
                ctx["n_cells"] = nx * ny
        except (TypeError, ValueError, OverflowError):
            pass
    panel = data.get("panel") or {}
    if isinstance(panel, dict):
        try:
            a, b = float(panel["a"]), float(panel["b"])
            if a > 0 and b > 0 and math.isfinite(a + b):
                ctx["ab"] = (a, b)
        except (KeyError, TypeError, ValueError):
            pass
    return ctx


def load_case(path: str | Path, overrides: Sequence[str] = ()) -> Case:
    """Read, override and validate a case file.

    Parameters
    ----------
    path : str or Path
        YAML case file.
    overrides : sequence of str
        ``dotted.key=value`` items applied in order after reading.

    Returns
    -------
    Case

    Raises
    ------
    CaseError
        Naming the file and, one per line, every failing dotted key and what is allowed.
    """
    path = Path(path)
    raw, line_map = _read_yaml(path)
    data = apply_overrides(raw, overrides)
    overridden = [tuple(o.partition("=")[0].strip().split(".")) for o in overrides]
    lines = {k: v for k, v in line_map.items()
             if not any(_str_path(k)[: len(o)] == o or o[: len(k)] == _str_path(k) for o in overridden)}
    return validate_case(data, source=str(path), default_name=safe_name(path.stem), lines=lines)


def _str_path(path: tuple) -> tuple:
    return tuple(str(p) for p in path)


def validate_case(data: dict, source: str = "<case>", default_name: str = "case",
                  lines: dict[tuple, int] | None = None) -> Case:
    """Validate a case mapping (already read and overridden); see :func:`load_case`.

    ``lines`` (path tuple -> YAML line, from :func:`yaml_line_map`) adds ``[line N]`` to messages.
    """
    data = dict(data)
    data.setdefault("name", default_name)
    user_mats = data.get("materials") or {}
    if isinstance(user_mats, dict):
        merged = builtin_material_specs()
        for mname, spec in user_mats.items():
            base = merged.get(mname)
            # A partial entry for a built-in name overrides single properties of it.
            same_kind = isinstance(spec, dict) and spec.get("kind", base and base["kind"]) == (base or {}).get("kind")
            merged[mname] = {**base, **spec} if base is not None and same_kind else spec
        data["materials"] = merged
        names = set(merged)
    else:
        names = set(builtin_material_specs())
    try:
        case = Case.model_validate(data, context=_context(data, names))
    except ValidationError as exc:
        raise CaseError(_format_errors(source, exc, lines or {})) from None
    problems = _cross_checks(case)
    if problems:
        raise CaseError(f"{source}: invalid case:\n" + "\n".join(f"  {p}" for p in problems))
    return case


def _cross_checks(case: Case) -> list[str]:
    """Checks spanning sections (run once every field is valid)."""
    out = []
    plies = case.plies()
    has_piezo = any(p.voltage_sign for p in plies)
    for i, (layer, ply) in enumerate(zip(case.panel.layers, plies)):
        if layer.voltage_sign is not None and not ply.voltage_sign:
            out.append(f"panel.layers.{i}.voltage_sign: only allowed on piezoelectric layers "
                       f"({layer.material!r} has d31 = d32 = 0)")
    patches = case.patches()
    if patches and not has_piezo:
        out.append("piezo.patches: patches given but no layer of panel.layers is piezoelectric")
    names = [p.name for p in patches]
    if len(set(names)) != len(names):
        out.append(f"piezo.patches: patch names must be unique, got {names}")
    if patches and has_piezo and case.v_max() is None:
        out.append("piezo.v_max: required (> 0 V) because no piezoelectric material has e_max")
    if case.sensors.kind == "displacement" and not case.sensors.points:
        out.append("sensors.points: required (list of [x, y]) when sensors.kind is 'displacement'")
    if case.sensors.patches is not None:
        for i, n in enumerate(case.sensors.patches):
            if n not in names:
                out.append(f"sensors.patches.{i}: unknown patch {n!r}; known: {names}")
    if case.control.actuators is not None:
        for i, n in enumerate(case.control.actuators):
            if n not in names:
                out.append(f"control.actuators.{i}: unknown patch {n!r}; known: {names}")
    if case.control.controller != "none" and not patches:
        out.append("control.controller: a controller needs piezo.patches (actuators)")
    sl = case.simulation.search_lambda
    if sl is not None and not sl[0] < sl[1]:
        out.append(f"simulation.search_lambda: need [low, high] with low < high, got {list(sl)}")
    samples = case.simulation.duration * case.control.sample_rate_hz
    if samples > MAX_CONTROL_SAMPLES:
        out.append(f"simulation.duration x control.sample_rate_hz = {samples:.3g} controller samples; allowed: "
                   f"at most {MAX_CONTROL_SAMPLES:.0e} (shorten the duration or lower the rate)")
    if not case.simulation.control_on < case.simulation.duration:
        out.append(f"simulation.control_on: must be < simulation.duration = {case.simulation.duration}")
    return out


def _line_of(loc: list, lines: dict[tuple, int]) -> str:
    for k in range(len(loc), 0, -1):
        n = lines.get(tuple(loc[:k]))
        if n is not None:
            return f" [line {n}]"
    return ""


def _format_errors(source: str, exc: ValidationError, lines: dict[tuple, int]) -> str:
    out = []
    errors = exc.errors(include_url=False)
    # A list whose items all failed also reports "too short": keep only the item errors.
    item_locs = [e["loc"] for e in errors]
    errors = [e for e in errors if not (e["type"] == "too_short" and any(
        len(l) > len(e["loc"]) and l[: len(e["loc"])] == e["loc"] for l in item_locs))]
    for err in errors:
        loc = [p for p in err["loc"] if not (isinstance(p, str) and p.startswith(TAG_PREFIX))]
        msg = err["msg"]
        if msg.startswith("Value error, "):
            msg = msg[len("Value error, "):]
        if err["type"] == "extra_forbidden":
            allowed = _allowed_keys(err["loc"][:-1])
            msg = "unknown key" + (f"; allowed: {', '.join(allowed)}" if allowed else "")
        elif err["type"] == "missing":
            msg = "required key is missing"
        err_input = err.get("input")
        if (err["type"] not in ("missing", "extra_forbidden") and _is_scalar(err_input)
                and "got " not in msg):
            got = repr(err_input)
            msg += f" (got {got if len(got) <= 80 else got[:77] + '...'})"
        out.append(f"  {'.'.join(map(str, loc)) or '<top level>'}: {msg}{_line_of(loc, lines)}")
    return f"{source}: invalid case ({len(out)} error{'s' * (len(out) != 1)}):\n" + "\n".join(out)


def _is_scalar(v: Any) -> bool:
    return isinstance(v, (str, int, float, bool)) or v is None


def _unwrap(tp: Any, tag: str | None = None) -> list[tuple[Any, str | None]]:
    """Candidate (type, union tag) pairs behind Annotated/Optional/Union."""
    origin = get_origin(tp)
    if origin is Annotated:
        base, *meta = get_args(tp)
        tags = [m.tag for m in meta if isinstance(m, Tag)]
        return _unwrap(base, tags[0] if tags else tag)
    if origin is Union or type(tp).__name__ == "UnionType":
        return [c for a in get_args(tp) for c in _unwrap(a, tag)]
    return [(tp, tag)]


def _allowed_keys(loc: Sequence[Any]) -> list[str]:
    """Allowed keys of the mapping at pydantic location ``loc`` (best effort)."""
    current: list[Any] = [Case]
    for part in loc:
        nxt: list[Any] = []
        for tp in current:
            for t, tag in _unwrap(tp):
                origin = get_origin(t)
                if isinstance(part, str) and part.startswith(TAG_PREFIX):
                    if tag == part:
                        nxt.append(t)
                elif isinstance(t, type) and issubclass(t, BaseModel) and isinstance(part, str):
                    nxt.extend(f.annotation for n, f in t.model_fields.items() if part in (n, f.alias))
                elif origin in (tuple, list) and isinstance(part, int):
                    nxt.extend(a for a in get_args(t) if a is not Ellipsis)
                elif origin is dict:
                    nxt.append(get_args(t)[1])
        current = nxt
    keys: list[str] = []
    for tp in current:
        for t, _ in _unwrap(tp):
            if isinstance(t, type) and issubclass(t, BaseModel):
                keys.extend(f.alias or n for n, f in t.model_fields.items())
    return sorted(set(keys))


# ---------------------------------------------------------------------------------- digests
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
