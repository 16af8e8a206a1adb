"""Study manifests: load, validate and resolve a TOML study file; expand it into tasks.

>>> study = load_study("studies/paper.toml")          # raises StudyError on any user error
>>> [t.name for t in study.tasks()][:2]
['D6_alpha45-…', 'D6_alpha60-…']

Everything that can be wrong with a study file is found here, before anything runs: a missing
or unparsable file, unknown keys (with a did-you-mean), wrong types, non-physical values,
cross-field rules, a bad grid.  :class:`StudyError` carries every problem as
``(file, field, what was expected)``; the CLI prints them and exits with status 2.

A task is a pure function of its parameters: the flat dotted-key dict of ``docs/dataset.md``
with every default resolved and its own ``seed``.  The seed is derived reproducibly from the
master seed, the task's other parameters and its replica index (numpy ``SeedSequence``); the
task name is ``D8_alpha60-<first 8 hex digits of sha256(canonical JSON of the parameters)>``.

``[grid]`` is a Cartesian product, one cube dimension per key.  Its sub-table ``[grid.zip]``
ties keys together: their arrays have equal length and move together, as one dimension named
after the first key; the other tied keys are coordinates along it (see docs/running.md).
"""
from __future__ import annotations

import collections
import dataclasses
import difflib
import hashlib
import itertools
import json
import math
import os
import re
from pathlib import Path
from typing import Any, Iterable

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover
    import tomli as tomllib  # type: ignore[no-redef]

import numpy as np

from sim.atomic import write_text_atomic
from . import schema
from .schema import FIELD_BY_NAME, FIELDS, GRID_SHORTHANDS, SECTIONS, TOP_LEVEL

__all__ = [
    "HopperError", "StudyError", "RunError", "Study", "Task", "load_study", "parse_study",
    "canonical_json", "param_hash",
    "derive_seed", "task_name", "task_count", "grid_points", "dim_name", "write_resolved",
    "TASK_PARAMETERS",
]

#: the task-parameter fields, in schema order (the keys of a task's params, plus "seed")
TASK_PARAMETERS: tuple[str, ...] = tuple(f.name for f in FIELDS if f.is_task_parameter)
#: task parameters left out of a task's parameters while they hold their default
ADDED_LATER: tuple[str, ...] = tuple(f.name for f in FIELDS
                                     if f.is_task_parameter and f.added_later)
_DIM_OF_FIELD = {v: k for k, v in GRID_SHORTHANDS.items()}


class HopperError(Exception):
    """A problem hopper reports without a traceback: one or more ``(where, field, message)``
    problems, printed as ``hopper: <label>: <where>: <field>: <message>``; the command exits
    with :attr:`exit_status`."""

    exit_status = 2
    label = "error"

    def __init__(self, file: str | os.PathLike, field: str | None = None,
                 message: str = "", problems: Iterable[tuple[str, str | None, str]] = ()):
        self.problems: list[tuple[str, str | None, str]] = list(problems)
        if message:
            self.problems.insert(0, (str(file), field, message))
        super().__init__(str(self))

    @staticmethod
    def _line(file: str, field: str | None, message: str) -> str:
        return f"{file}: {field}: {message}" if field else f"{file}: {message}"

    def lines(self) -> list[str]:
        return [self._line(*p) for p in self.problems]

    def __str__(self) -> str:
        return "\n".join(self.lines())


class StudyError(HopperError):
    """A user error in a study file (exit status 2)."""


class RunError(HopperError):
    """A run-time failure that is not an error in the study file: a dask scheduler that
    cannot be reached, a task function or module that cannot be imported (exit status 1,
    printed as ``hopper: run failed: ...``)."""

    exit_status = 1
    label = "run failed"


# ----------------------------------------------------------------------------- hashing, seeds
def canonical_json(params: dict) -> str:
    """Canonical JSON of a parameter dict: sorted keys, no whitespace, no NaN; an infinite
    value (``wall.spring_memory = inf``) is written as the string ``"inf"``."""
    params = {k: ("inf" if isinstance(v, float) and v == float("inf") else v)
              for k, v in params.items()}
    return json.dumps(params, sort_keys=True, separators=(",", ":"), ensure_ascii=True,
                      allow_nan=False)


def param_hash(params: dict) -> str:
    """Full sha256 hex digest of the canonical JSON of ``params``."""
    return hashlib.sha256(canonical_json(params).encode("utf-8")).hexdigest()


def derive_seed(master_seed: int, params: dict, replica: int = 0) -> int:
    """A task's seed (0 <= seed < 2**32) from the master seed, its parameters and replica.

    ``params`` must not contain ``seed``.  Reproducible across platforms and runs; different
    parameters or replicas give independent streams (numpy SeedSequence hashing).
    """
    if "seed" in params:
        params = {k: v for k, v in params.items() if k != "seed"}
    words = np.frombuffer(hashlib.sha256(canonical_json(params).encode()).digest(), dtype="<u4")
    ss = np.random.SeedSequence([int(master_seed), int(replica), *(int(w) for w in words)])
    return int(ss.generate_state(1, dtype=np.uint32)[0])


def task_count(grid: dict[str, list], replicas: int, zipped: dict[str, list] | None = None
               ) -> int:
    """Tasks a grid expands to (computed, not expanded).

    Parameters
    ----------
    grid : dict
        The ``[grid]`` keys: field name -> values (a Cartesian product).
    replicas : int
        Independent seeds per grid point.
    zipped : dict, optional
        The ``[grid.zip]`` keys: field name -> values of one common length, one axis.

    Returns
    -------
    int
        The product of the arrays' lengths (the zip counted once) times ``replicas``.
    """
    axes = [len(v) for v in grid.values()]
    if zipped:
        axes.append(len(next(iter(zipped.values()))))
    return math.prod(axes) * replicas


def grid_points(grid: dict[str, list], zipped: dict[str, list] | None = None
                ) -> Iterable[dict[str, Any]]:
    """Every grid point as ``{field name: value}``, in task order.

    Parameters
    ----------
    grid : dict
        The ``[grid]`` keys: field name -> values, combined as a Cartesian product.
    zipped : dict, optional
        The ``[grid.zip]`` keys: field name -> values of one common length; their i-th
        values go together, as one more (last) axis of the product.

    Yields
    ------
    dict
        Field name -> value of one point: the ``[grid]`` keys, then the tied keys.
    """
    keys = list(grid)
    rows = [dict(zip(zipped, row)) for row in zip(*zipped.values())] if zipped else [{}]
    for combo in itertools.product(*(grid[k] for k in keys)):
        for row in rows:
            yield {**dict(zip(keys, combo)), **row}


def dim_name(field_name: str) -> str:
    """Cube dimension of a swept field: ``D``, ``alpha``, else the dotted name itself."""
    return _DIM_OF_FIELD.get(field_name, field_name)


def _fmt_value(v: Any) -> str:
    if isinstance(v, float) and v.is_integer() and abs(v) < 1e15:
        s = str(int(v))
    elif isinstance(v, float):
        s = repr(v)
    else:
        s = str(v)
    return re.sub(r"[^A-Za-z0-9.+-]", "-", s)


def task_name(coords: dict[str, Any], params: dict,
              tied: dict[str, tuple[str, Any]] | None = None) -> str:
    """``D8_alpha60-3f2a91c0``: the swept coordinates, then 8 hex digits of the params hash.

    Parameters
    ----------
    coords : dict
        Dimension -> value, in grid order (``replica`` last).
    params : dict
        The task's parameters (the hash).
    tied : dict, optional
        The ``[grid.zip]`` coordinates: name -> ``(dimension, value)``; each is written right
        after its dimension (``D8_mu_s0.4_mu_d0.3-…``).  Without it the name is as before.
    """
    after: dict[str, list[str]] = {}
    for name, (dim, value) in (tied or {}).items():
        after.setdefault(dim, []).append(name.rsplit(".", 1)[-1] + _fmt_value(value))
    parts = []
    for dim, value in coords.items():
        if dim == "replica":
            parts.append(f"rep{int(value)}")
        else:
            parts.append(dim.rsplit(".", 1)[-1] + _fmt_value(value))
        parts += after.get(dim, [])
    stem = "_".join(parts) if parts else "task"
    return f"{stem}-{param_hash(params)[:8]}"


def _at_default(params: dict, name: str) -> bool:
    """Whether task parameter ``name`` (one of :data:`ADDED_LATER`) holds its default in the
    resolved ``params``; an inherited wall field (default None) does when it and its
    ``[contact]`` field both hold the ``[contact]`` default."""
    f = FIELD_BY_NAME[name]
    if f.default is None and name in schema.WALL_INHERITED:
        contact = FIELD_BY_NAME["contact." + f.key].default
        return params[name] == contact and params["contact." + f.key] == contact
    return params[name] == f.default


# ----------------------------------------------------------------------------- data classes
@dataclasses.dataclass(frozen=True)
class Task:
    """One simulation: its name, full parameters (with ``seed``) and cube coordinates."""

    name: str
    params: dict
    coords: dict           # dim name -> value, in grid order (plus "replica" if replicas > 1)
    replica: int = 0
    #: the [grid.zip] keys after the first: coordinate name -> (its dimension, value)
    tied: dict = dataclasses.field(default_factory=dict)

    @property
    def hash(self) -> str:
        return param_hash(self.params)

    def cost(self) -> float:
        """Particle-steps: count * (settle_time + duration) / dt."""
        p = self.params
        return p["grains.count"] * (p["protocol.settle_time"] + p["protocol.duration"]) \
            / p["protocol.dt"]


@dataclasses.dataclass
class Study:
    """A validated study with every default resolved."""

    path: Path
    name: str
    description: str
    seed: int
    replicas: int
    base: dict             # task parameters (dotted keys) not swept, every default resolved
    grid: dict             # dotted field name -> list of values (study-file order)
    execution: dict        # workers, threads_per_task, scheduler, checkpoint_interval, retries
    #: [grid.zip]: dotted field name -> values of one common length (the first key: the dim)
    zip: dict = dataclasses.field(default_factory=dict)

    @property
    def swept(self) -> list[str]:
        """Every swept field name: the ``[grid]`` keys, then the ``[grid.zip]`` keys."""
        return list(self.grid) + list(self.zip)

    @property
    def zip_dim(self) -> str | None:
        """The dimension of the ``[grid.zip]`` keys (named after the first), or None."""
        return dim_name(next(iter(self.zip))) if self.zip else None

    @property
    def dims(self) -> list[str]:
        """Cube dimensions of the grid, in order: the ``[grid]`` keys, the zip's one, then
        ``replica`` when replicas > 1."""
        d = [dim_name(k) for k in self.grid] + ([self.zip_dim] if self.zip else [])
        return d + (["replica"] if self.replicas > 1 else [])

    @property
    def n_tasks(self) -> int:
        """The number of tasks :meth:`tasks` gives (grid points x replicas), not expanded."""
        return task_count(self.grid, self.replicas, self.zip)

    @property
    def coords(self) -> dict[str, list]:
        """Dimension name -> coordinate values."""
        c = {dim_name(k): list(v) for k, v in self.grid.items()}
        if self.zip:
            c[self.zip_dim] = list(next(iter(self.zip.values())))
        if self.replicas > 1:
            c["replica"] = list(range(self.replicas))
        return c

    @property
    def tied_coords(self) -> dict[str, tuple[str, list]]:
        """The non-index coordinates of the tied ``[grid.zip]`` keys after the first:
        coordinate name -> ``(dimension, values)``."""
        return {dim_name(k): (self.zip_dim, list(v)) for k, v in list(self.zip.items())[1:]}

    def tasks(self) -> list[Task]:
        """Expand the grid (Cartesian product, the zip one axis, replicas innermost) into
        tasks."""
        out = []
        tied_keys = list(self.zip)[1:]
        for point in grid_points(self.grid, self.zip):
            for rep in range(self.replicas):
                params = {k: point.get(k, self.base.get(k)) for k in TASK_PARAMETERS}
                for k in schema.WALL_INHERITED:      # unset wall values follow [contact]
                    params[k] = schema.wall_value(params, k)
                for k in [k for k in ADDED_LATER if _at_default(params, k)]:
                    del params[k]                    # at their default: as before they existed
                params["seed"] = derive_seed(self.seed, params, rep)
                coords = {dim_name(k): v for k, v in point.items() if k not in tied_keys}
                tied = {dim_name(k): (self.zip_dim, point[k]) for k in tied_keys}
                if self.replicas > 1:
                    coords["replica"] = rep
                out.append(Task(task_name(coords, params, tied), params, coords, rep, tied))
        return out

    def resolved(self) -> dict:
        """The manifest as a nested dict, every default filled in (grid keys only in [grid],
        tied keys only in its sub-table ``zip``)."""
        d: dict[str, Any] = {"name": self.name, "description": self.description,
                             "seed": self.seed, "replicas": self.replicas}
        d["grid"] = {dim_name(k): list(v) for k, v in self.grid.items()}
        if self.zip:
            d["grid"]["zip"] = {dim_name(k): list(v) for k, v in self.zip.items()}
        for sec in SECTIONS:
            d[sec] = {}
        for f in FIELDS:
            if not f.section or f.name in self.grid or f.name in self.zip:
                continue
            src = self.execution if f.section == "execution" else self.base
            d[f.section][f.key] = src[f.key if f.section == "execution" else f.name]
        return d

    def to_toml(self) -> str:
        """The resolved manifest as TOML text; loading it gives back the same study."""
        d = self.resolved()
        out = ["# hopperflow study manifest as run: every default resolved",
               f"# source: {self.path}", ""]
        for k in TOP_LEVEL:
            out.append(f"{_toml_key(k)} = {_toml_value(d[k])}")
        out += ["", "[grid]"]
        for k, v in d["grid"].items():
            if k != "zip":
                out.append(f"{_toml_key(k)} = {_toml_value(v)}")
        if self.zip:
            out += ["", "[grid.zip]"]
            for k, v in d["grid"]["zip"].items():
                out.append(f"{_toml_key(k)} = {_toml_value(v)}")
        for sec in SECTIONS:
            out += ["", f"[{sec}]"]
            for f in FIELDS:
                if f.section != sec:
                    continue
                if f.name in self.grid:
                    out.append(f"# {f.key}: swept in [grid]")
                elif f.name in self.zip:
                    out.append(f"# {f.key}: tied in [grid.zip]")
                elif d[sec][f.key] is None:            # a wall value following a swept one
                    out.append(f"# {f.key}: the [contact] value at each grid point (swept)")
                else:
                    unit = "" if f.unit in ("1", "—") else f"   # {f.unit}"
                    out.append(f"{_toml_key(f.key)} = {_toml_value(d[sec][f.key])}{unit}")
        return "\n".join(out) + "\n"


def _toml_key(k: str) -> str:
    return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else json.dumps(k, ensure_ascii=False)


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {v!r} as TOML")


def write_resolved(study: Study, path: str | os.PathLike) -> Path:
    """Write the resolved manifest atomically (temporary file in the same folder, rename)."""
    return write_text_atomic(path, study.to_toml())


# ----------------------------------------------------------------------------- loading
def load_study(path: str | os.PathLike) -> Study:
    """Read and validate a study file; raise :class:`StudyError` on any problem."""
    path = Path(path)
    file = str(path)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise StudyError(file, None, "no such file (expected a TOML study file)") from None
    except IsADirectoryError:
        raise StudyError(file, None, "is a directory (expected a TOML study file)") from None
    except OSError as e:
        raise StudyError(file, None, f"cannot read the file: {e.strerror or e}") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise StudyError(file, None, f"not UTF-8 text (at byte {e.start}); expected a TOML "
                                     "study file") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise StudyError(file, None, f"not valid TOML: {e}") from None
    return parse_study(data, path)


def _suggest(word: str, candidates: Iterable[str]) -> str:
    m = difflib.get_close_matches(word, list(candidates), n=1, cutoff=0.6)
    return f"; did you mean {m[0]!r}?" if m else ""


def _flatten(table: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in table.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(_flatten(v, key + "."))
        else:
            out[key] = v
    return out


def _grid_key(gkey: str, gval: Any, label: str, values: dict, taken: dict,
              bad, *, table: str = "[grid]", distinct: bool = True) -> tuple[str, list] | None:
    """Check one key of ``[grid]`` or ``[grid.zip]`` and normalise its values.

    Parameters
    ----------
    gkey : str
        The key as written (``D``, ``alpha`` or a dotted task-parameter name).
    gval : Any
        Its value, expected an array of values of that field.
    label : str
        The field name in messages (``grid.D``, ``grid.zip.wall.mu_s``).
    values : dict
        The scalar fields set elsewhere in the study (a swept one must not be among them).
    taken : dict
        The fields swept so far in this table (a key must not come twice).
    bad : callable
        ``bad(field, message)`` records a problem.
    table : str
        The table's name in messages.
    distinct : bool
        Whether the values must be distinct (a dimension's coordinate).

    Returns
    -------
    tuple or None
        ``(dotted field name, normalised values)``, or None after recording the problems.
    """
    fname = GRID_SHORTHANDS.get(gkey, gkey)
    f = FIELD_BY_NAME.get(fname)
    if f is None or not f.is_task_parameter:
        choices = list(GRID_SHORTHANDS) + list(TASK_PARAMETERS)
        why = ("cannot be swept (only task parameters can)" if f is not None
               else "unknown parameter")
        bad(label, f"{why}; expected D, alpha or the dotted name of a task parameter such "
                   f"as \"contact.mu_s\"" + _suggest(gkey, choices))
        return None
    if fname in schema.NOT_SWEEPABLE:
        bad(label, f"{fname} cannot be swept: {schema.NOT_SWEEPABLE[fname]}")
        return None
    if fname in taken:
        bad(label, f"{fname} is swept twice in {table} (as {dim_name(fname)} and {fname})")
        return None
    if fname in values:
        bad(label, f"{fname} is set both in [{f.section}] and in {table}; expected it in "
                   "one place")
        return None
    if not isinstance(gval, list):
        example = f.default if f.default is not None else \
            FIELD_BY_NAME["contact." + f.key].default     # an unset [wall] value's
        bad(label, f"expected an array of values, e.g. {gkey} = [{_toml_value(example)}"
                   f"], got {schema._describe(gval)}")
        return None
    if not gval:
        bad(label, "expected a non-empty array of values, got []")
        return None
    normed, ok = [], True
    for i, v in enumerate(gval):
        norm, err = schema.check_value(f, v)
        if err:
            bad(f"{label}[{i}]", err)
            ok = False
        else:
            normed.append(norm)
    if not ok:
        return None
    dups = sorted({repr(v) for v, n in collections.Counter(normed).items() if n > 1})
    if distinct and dups:
        bad(label, "expected distinct values, got duplicates: " + ", ".join(dups))
        return None
    return fname, normed


def _parse_zip(zip_raw: Any, values: dict, grid: dict, bad) -> dict[str, list]:
    """Check ``[grid.zip]``: at least two keys, none also in ``[grid]``, arrays of one
    length, the first key's values distinct (it names the dimension).

    Returns
    -------
    dict
        Dotted field name -> normalised values, in the table's order; empty after recording
        a problem with ``bad(field, message)``.
    """
    if not isinstance(zip_raw, dict):
        bad("grid.zip", "expected a table [grid.zip] of tied keys, e.g. [grid.zip] "
                        "\"wall.mu_s\" = [0.4, 0.5] and \"wall.mu_d\" = [0.3, 0.4], got "
                        f"{schema._describe(zip_raw)}")
        return {}
    flat = _flatten(zip_raw)
    if len(flat) < 2:
        bad("grid.zip", f"expected at least 2 tied keys, got {len(flat)}"
                        + (f" ({', '.join(flat)}); a single key belongs in [grid]" if flat
                           else ""))
        return {}
    zipped: dict[str, list] = {}
    ok = True
    for i, (gkey, gval) in enumerate(flat.items()):
        label = f"grid.zip.{gkey}"
        fname = GRID_SHORTHANDS.get(gkey, gkey)
        if fname in grid:
            bad(label, f"{fname} is both in [grid] and in [grid.zip]; expected it in one "
                       "of them")
            ok = False
            continue
        checked = _grid_key(gkey, gval, label, values, zipped, bad, table="[grid.zip]",
                            distinct=(i == 0))
        if checked is None:
            ok = False
        else:
            zipped[checked[0]] = checked[1]
    if not ok:
        return {}
    lengths = {len(v) for v in zipped.values()}
    if len(lengths) > 1:
        said = ", ".join(f"{dim_name(k)} has {len(v)}" for k, v in zipped.items())
        bad("grid.zip", f"expected arrays of equal length (tied keys move together), got "
                        f"{said} values")
        return {}
    return zipped


def parse_study(data: dict, path: str | os.PathLike = "<study>") -> Study:
    """Validate a parsed TOML document and resolve it into a :class:`Study`."""
    path = Path(path)
    file = str(path)
    problems: list[tuple[str, str | None, str]] = []

    def bad(fld: str | None, msg: str) -> None:
        problems.append((file, fld, msg))

    top_allowed = list(TOP_LEVEL) + list(SECTIONS) + ["grid"]
    all_dotted = [f.name for f in FIELDS if f.section]
    values: dict[str, Any] = {}      # dotted/top-level field name -> normalised value
    grid_raw: dict[str, Any] = {}

    for key, val in data.items():
        if key not in top_allowed:
            hint = _suggest(key, top_allowed)
            if not hint and key in {f.key for f in FIELDS if f.section}:
                owner = next(f.section for f in FIELDS if f.key == key and f.section)
                hint = f"; did you mean [{owner}] {key}?"
            bad(key, "unknown field (expected one of: " + ", ".join(top_allowed) + ")" + hint)
        elif key in SECTIONS or key == "grid":
            if not isinstance(val, dict):
                bad(key, f"expected a table [{key}], got {schema._describe(val)}")
            elif key == "grid":
                grid_raw = val
            else:
                sec_fields = [f.key for f in FIELDS if f.section == key]
                for k, v in val.items():
                    name = f"{key}.{k}"
                    if k not in sec_fields:
                        hint = _suggest(k, sec_fields) or _suggest(name, all_dotted)
                        bad(name, f"unknown field in [{key}] (expected one of: "
                                  + ", ".join(sec_fields) + ")" + hint)
                        continue
                    norm, err = schema.check_value(FIELD_BY_NAME[name], v)
                    if err:
                        bad(name, err)
                    else:
                        values[name] = norm
        else:
            norm, err = schema.check_value(FIELD_BY_NAME[key], val)
            if err:
                bad(key, err)
            else:
                values[key] = norm

    if "name" not in values and not any(p[1] == "name" for p in problems):
        stem = path.stem
        if schema.SAFE_NAME(stem):
            values["name"] = stem
        else:
            bad("name", f"not given, and the file name {stem!r} is not {schema.SAFE_NAME.text}; "
                        "set name = \"...\"")

    # ---- grid
    grid_raw = dict(grid_raw)
    zip_raw = grid_raw.pop("zip", None)
    grid: dict[str, list] = {}
    for gkey, gval in _flatten(grid_raw).items():
        checked = _grid_key(gkey, gval, f"grid.{gkey}", values, grid, bad)
        if checked is not None:
            grid[checked[0]] = checked[1]
    zipped = _parse_zip(zip_raw, values, grid, bad) if zip_raw is not None else {}

    # ---- resolve defaults
    def get(name: str) -> Any:
        return values.get(name, FIELD_BY_NAME[name].default)

    swept = {**grid, **zipped}
    base = {k: get(k) for k in TASK_PARAMETERS if k not in swept}
    execution = {f.key: get(f.name) for f in FIELDS if f.section == "execution"}

    # ---- the study's size, counted before anything is expanded
    replicas, limit = get("replicas"), execution["max_tasks"]
    n_tasks = task_count(grid, replicas, zipped)
    if n_tasks > limit:
        points = n_tasks // replicas
        bad("replicas" if replicas > points else "grid",
            f"the study expands to {points} grid point{'s' * (points != 1)} × {replicas} "
            f"replica{'s' * (replicas != 1)} = {n_tasks} tasks, more than [execution] "
            f"max_tasks = {limit}; expected at most {limit} tasks (raise max_tasks for a "
            "study that means it)")

    # ---- threads: a task runs on at most its engine's row chunks
    chunk_values = swept.get("protocol.chunks", [base.get("protocol.chunks")])
    if None not in chunk_values and execution["threads_per_task"] > min(chunk_values):
        bad("execution.threads_per_task",
            f"expected at most protocol.chunks = {min(chunk_values)} (a chunk of the engine "
            f"runs on one thread at a time), got {execution['threads_per_task']}; raise "
            "protocol.chunks to use more threads (it changes the numbers by round-off)")

    # ---- cross-field rules, on the scalar fields and on every grid point
    if not problems:
        seen: set[tuple[str, str]] = set()
        for point in grid_points(grid, zipped):
            params = {**base, **point}
            for fields, blamed, msg in schema.cross_check(params):
                involved = [k for k in fields if k in swept]
                if not involved:
                    where, text = blamed, msg
                else:
                    tgt = blamed if blamed in swept else involved[0]
                    where = ("grid.zip." if tgt in zipped else "grid.") + dim_name(tgt)
                    at = ", ".join(f"{dim_name(k)} = {_toml_value(point[k])}"
                                   for k in involved)
                    text = f"at {at}: {msg}"
                if (where, text) not in seen:
                    seen.add((where, text))
                    bad(where, text)
            if len(seen) >= 20:
                break

    if problems:
        raise StudyError(file, problems=problems)
    for k in schema.WALL_INHERITED:     # an unset wall value is the [contact] one, resolved
        if base.get(k, 0) is None and "contact." + k.split(".", 1)[1] not in swept:  # here
            base[k] = base["contact." + k.split(".", 1)[1]]  # unless that one is swept
    return Study(path=path, name=values["name"], description=get("description"),
                 seed=get("seed"), replicas=get("replicas"), base=base, grid=grid,
                 execution=execution, zip=zipped)
