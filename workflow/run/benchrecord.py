"""The bench record ``<output>/.bench.json``: the throughput ``hopper bench`` measured, one
entry per integrator, time step (and, for the implicit integrator, dashpot tolerance) and
number of grains.

``hopper bench`` (:mod:`workflow.run.bench`) adds its result with :func:`save_entry`, replacing
the entry of the same integrator, step and grains and keeping the others; ``hopper plan``
(:mod:`workflow.run.plan`) picks the entry of a study's integrator and step, nearest to its
tasks' grains, with :func:`select_entry`. The file (version 2)::

    {"format": "hopperflow-bench", "version": 2,
     "entries": [{"integrator": "gear4", "dt": 1e-06, "particle_steps_per_s": 7.1e6, ...},
                 {"integrator": "verlet", "dt": 5e-06, ...}]}

each entry being one :func:`workflow.run.bench.run_bench` result; an implicit entry also names its
``dashpot_tolerance`` (m/s; an implicit entry without it was measured at the default,
:data:`DEFAULT_DASHPOT_TOLERANCE`). A file of an older hopperflow
is one result at the top level: it is read as a single entry, and when it names no
integrator and step (written before ``hopper bench`` had ``--integrator`` and ``--dt``) it
describes the bench's default, the Gear scheme at dt = 1e-6 s. Nothing here runs the engine
or reads its constants (the file is written by :mod:`sim.atomic`).
"""
from __future__ import annotations

import json
import math
import os
from pathlib import Path

from sim.atomic import write_text_atomic

__all__ = ["BENCH_FILE", "DEFAULT_INTEGRATOR", "DEFAULT_DT", "DEFAULT_DASHPOT_TOLERANCE",
           "THROUGHPUT_KEYS", "record_path", "dashpot_key", "nondefault_tolerance",
           "entry_key", "entry_grains", "entry_throughput", "entry_throughput_for",
           "read_entries", "merge_entry", "save_entry", "same_step", "same_tolerance",
           "select_entry", "describe_key"]

BENCH_FILE = ".bench.json"
FORMAT = "hopperflow-bench"
VERSION = 2
DEFAULT_INTEGRATOR = "gear4"   # what `hopper bench` times without --integrator
DEFAULT_DT = 1e-6              # s, what `hopper bench` times without --dt
THROUGHPUT_KEYS = ("particle_steps_per_s", "particle_steps_per_second", "throughput")
_DT_RTOL = 1e-9                # steps this close (relative) are the same step
#: m/s, the implicit integrator's default dashpot tolerance (the engine's
#: ``sim.kernels.dissipation.TOL_V``, which this module does not import; a test pins them equal)
DEFAULT_DASHPOT_TOLERANCE = 1e-7


def record_path(output: str | os.PathLike = "outputs") -> Path:
    """The bench record of the output root ``output``: ``<output>/.bench.json``."""
    return Path(output) / BENCH_FILE


def entry_key(entry: dict) -> tuple[str, float, float | None]:
    """``(integrator, dt, dashpot tolerance)`` of a bench entry, dt in s, the tolerance in m/s
    for the implicit integrator and ``None`` for the others; an entry naming neither
    integrator nor step (an old single-entry file) is the default, ``("gear4", 1e-6, None)``."""
    integrator = str(entry.get("integrator", DEFAULT_INTEGRATOR))
    return integrator, float(entry.get("dt", DEFAULT_DT)), dashpot_key(
        integrator, entry.get("dashpot_tolerance"))


def dashpot_key(integrator: str, tolerance) -> float | None:
    """The dashpot tolerance (m/s) that tells apart two benches or tasks of ``integrator``:
    ``tolerance`` (or its default) for the implicit integrator, ``None`` for the others."""
    if integrator != "implicit":
        return None
    return float(DEFAULT_DASHPOT_TOLERANCE if tolerance is None else tolerance)


def nondefault_tolerance(integrator: str, tolerance) -> float | None:
    """The implicit integrator's dashpot tolerance (m/s) when it is not the default (what
    messages and commands must name), else ``None``."""
    tol = dashpot_key(integrator, tolerance)
    return None if tol is None or same_step(tol, DEFAULT_DASHPOT_TOLERANCE) else tol


def same_tolerance(a: float | None, b: float | None) -> bool:
    """Whether two :func:`dashpot_key` values are the same (both ``None``, or equal up to
    round-off)."""
    return a == b or (a is not None and b is not None and same_step(a, b))


def _same_key(a: tuple, b: tuple) -> bool:
    """Whether two :func:`entry_key` keys are the same bench: integrator, step and tolerance."""
    return a[0] == b[0] and same_step(a[1], b[1]) and same_tolerance(a[2], b[2])


def entry_grains(entry: dict) -> int | None:
    """The number of grains a bench entry timed, or ``None`` when it does not say."""
    g = entry.get("grains")
    return int(g) if isinstance(g, int) and not isinstance(g, bool) and g > 0 else None


def _same_bench(a: dict, b: dict) -> bool:
    """Whether two entries are the same measurement: key and number of grains (a bench of
    5000 grains does not replace one of 20000: the throughput per grain depends on it)."""
    return _same_key(entry_key(a), entry_key(b)) and entry_grains(a) == entry_grains(b)


def _grains_distance(entry: dict, grains: int | None) -> float:
    """How far (ratio-wise) an entry's grain count is from ``grains``; 0 when either is
    unknown."""
    g = entry_grains(entry)
    return 0.0 if grains is None or g is None else abs(math.log(g / grains))


def entry_throughput(entry: dict) -> float | None:
    """The measured throughput of a bench entry, particle-steps per second (grains x steps /
    wall s), or ``None`` when it has no usable one (key ``particle_steps_per_s``; also
    accepted: ``particle_steps_per_second``, ``throughput``)."""
    for k in THROUGHPUT_KEYS:
        v = _rate(entry.get(k))
        if v is not None:
            return v
    return None


def _rate(v) -> float | None:
    """``v`` as a throughput if it is a finite positive number (not a bool), else None."""
    if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v > 0:
        return float(v)
    return None


def entry_throughput_for(entry: dict, threads: int) -> tuple[float | None, str]:
    """The entry's throughput for tasks of ``threads`` engine threads (``threads_per_task``),
    particle-steps per second, and a note ("" when the bench ran that many threads).

    A bench of T > 1 threads times the serial engine in the same call
    (``serial_particle_steps_per_s``): 1-thread tasks get that figure, not the T-thread one.
    Otherwise the entry's own figure is returned with a note that says how it differs.
    """
    rate = entry_throughput(entry)
    bench_threads = entry.get("threads", 1)
    if not isinstance(bench_threads, int) or isinstance(bench_threads, bool):
        bench_threads = 1
    if bench_threads == threads:
        return rate, ""
    serial = _rate(entry.get("serial_particle_steps_per_s"))
    if threads == 1 and serial is not None:
        return serial, f"the serial run of a {bench_threads}-thread bench"
    return rate, (f"measured with {bench_threads} thread{'s' * (bench_threads != 1)}, the "
                  f"tasks use {threads}")


def _usable(entry) -> bool:
    if not isinstance(entry, dict) or entry_throughput(entry) is None:
        return False
    try:
        _, dt, tol = entry_key(entry)
    except (TypeError, ValueError):
        return False
    return math.isfinite(dt) and dt > 0 and (tol is None or (math.isfinite(tol) and tol > 0))


def read_entries(path: str | os.PathLike) -> list[dict]:
    """The usable entries of the bench record at ``path``, in file order.

    Parameters
    ----------
    path : path-like
        A ``.bench.json`` file, version 2 or an old single-entry one.

    Returns
    -------
    entries : list of dict
        Entries with a positive throughput and step; an old single-entry file gives one
        (possibly without ``integrator`` and ``dt``: see :func:`entry_key`).

    Raises
    ------
    OSError
        The file cannot be read.
    ValueError
        It is not JSON.
    """
    data = json.loads(Path(path).read_text(encoding="utf-8"))
    if isinstance(data, dict) and isinstance(data.get("entries"), list):
        entries = data["entries"]
    else:
        entries = [data]
    return [e for e in entries if _usable(e)]


def same_step(a: float, b: float) -> bool:
    """Whether two time steps (s), or two tolerances, are the same, up to float round-off."""
    return math.isclose(a, b, rel_tol=_DT_RTOL, abs_tol=0.0)


def merge_entry(entries: list[dict], entry: dict) -> list[dict]:
    """``entries`` with ``entry`` in place of the one of the same integrator, step, dashpot
    tolerance and number of grains (or appended); every entry named by its ``integrator``
    and ``dt`` (and an implicit one by its ``dashpot_tolerance``) explicitly."""
    return sorted([_named(e) for e in entries if not _same_bench(e, entry)]
                  + [_named(entry)], key=lambda e: (*entry_key(e), entry_grains(e) or 0))


def _named(entry: dict) -> dict:
    """``entry`` with its key written out (:func:`entry_key`)."""
    integ, dt, tol = entry_key(entry)
    return {**entry, "integrator": integ, "dt": dt,
            **({"dashpot_tolerance": tol} if tol is not None else {})}


def save_entry(output: str | os.PathLike, entry: dict, log=print) -> tuple[Path, int]:
    """Add one bench result to ``<output>/.bench.json`` (written atomically), replacing the
    entry of the same integrator, step, dashpot tolerance and number of grains and keeping
    the others.

    Parameters
    ----------
    output : path-like
        The output root.
    entry : dict
        A :func:`workflow.run.bench.run_bench` result (``integrator``, ``dt`` in s,
        ``particle_steps_per_s``).
    log : callable
        Told when an existing record cannot be read and is replaced.

    Returns
    -------
    path : Path
        The record.
    n_entries : int
        How many entries it holds now.
    """
    path = record_path(output)
    entries: list[dict] = []
    if path.exists():
        try:
            entries = read_entries(path)
        except (OSError, ValueError) as e:
            log(f"[hopper] warning: {path} is unreadable ({e}); writing a new bench record")
    entries = merge_entry(entries, entry)
    write_text_atomic(path, json.dumps({"format": FORMAT, "version": VERSION,
                                        "entries": entries}, indent=1))
    return path, len(entries)


def select_entry(entries: list[dict], integrator: str, dt: float,
                 dashpot_tolerance: float | None = None,
                 grains: int | None = None) -> tuple[dict | None, bool]:
    """The entry for ``integrator`` at step ``dt`` (and, implicit, ``dashpot_tolerance``):
    the exact one, else the one of the same integrator with the nearest step (ratio-wise,
    ties to the smaller step), among those of the same tolerance if there are any. Among
    entries of the same key, the one whose number of grains is nearest to ``grains``
    (ratio-wise; ties to the larger bench).

    Parameters
    ----------
    entries : list of dict
        From :func:`read_entries`.
    integrator : str
    dt : float
        Time step, s.
    dashpot_tolerance : float, optional
        m/s; the implicit integrator's (default :data:`DEFAULT_DASHPOT_TOLERANCE`), ignored
        for the others.
    grains : int, optional
        The tasks' number of grains; without it the first entry of a key is taken.

    Returns
    -------
    entry : dict or None
        ``None`` when no entry has that integrator.
    exact : bool
        Whether ``entry`` was measured at ``dt`` (and that tolerance) itself.
    """
    key = (integrator, dt, dashpot_key(integrator, dashpot_tolerance))
    same = [e for e in entries if entry_key(e)[0] == integrator]

    def nearest_grains(es):
        return min(es, key=lambda e: (_grains_distance(e, grains), -(entry_grains(e) or 0)))
    exact = [e for e in same if _same_key(entry_key(e), key)]
    if exact:
        return nearest_grains(exact), True
    if not same:
        return None, False
    same = [e for e in same if same_tolerance(entry_key(e)[2], key[2])] or same
    step = min(same, key=lambda e: (abs(math.log(entry_key(e)[1] / dt)), entry_key(e)[1]))
    return nearest_grains([e for e in same if _same_key(entry_key(e), entry_key(step))]), False


def describe_key(integrator: str, dt: float, dashpot_tolerance: float | None = None) -> str:
    """``gear4 at dt = 1e-06 s``: an integrator and step (s) for messages, with ``, dashpot
    tolerance 3e-06 m/s`` when an implicit one's tolerance is not the default."""
    tol = nondefault_tolerance(integrator, dashpot_tolerance)
    more = "" if tol is None else f", dashpot tolerance {tol:g} m/s"
    return f"{integrator} at dt = {dt:g} s{more}"
