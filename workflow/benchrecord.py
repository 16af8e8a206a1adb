"""The bench record ``<output>/.bench.json``: the throughput ``hopper bench`` measured, one
entry per integrator and time step.

``hopper bench`` (:mod:`workflow.bench`) adds its result with :func:`save_entry`, replacing
the entry of the same integrator and step and keeping the others; ``hopper plan``
(:mod:`workflow.plan`) picks the entry of a study's integrator and step with
:func:`select_entry`. The file (version 2)::

    {"format": "hopperflow-bench", "version": 2,
     "entries": [{"integrator": "gear4", "dt": 1e-06, "particle_steps_per_s": 7.1e6, ...},
                 {"integrator": "verlet", "dt": 5e-06, ...}]}

each entry being one :func:`workflow.bench.run_bench` result. A file of an older hopperflow
is one result at the top level: it is read as a single entry, and when it names no
integrator and step (written before ``hopper bench`` had ``--integrator`` and ``--dt``) it
describes the bench's default, the Gear scheme at dt = 1e-6 s. Nothing here imports the
engine.
"""
from __future__ import annotations

import json
import math
import os
from pathlib import Path

from .atomic import write_text_atomic

__all__ = ["BENCH_FILE", "DEFAULT_INTEGRATOR", "DEFAULT_DT", "THROUGHPUT_KEYS", "record_path",
           "entry_key", "entry_throughput", "entry_throughput_for", "read_entries",
           "merge_entry", "save_entry", "same_step", "select_entry", "describe_key"]

BENCH_FILE = ".bench.json"
FORMAT = "hopperflow-bench"
VERSION = 2
DEFAULT_INTEGRATOR = "gear4"   # what `hopper bench` times without --integrator
DEFAULT_DT = 1e-6              # s, what `hopper bench` times without --dt
THROUGHPUT_KEYS = ("particle_steps_per_s", "particle_steps_per_second", "throughput")
_DT_RTOL = 1e-9                # steps this close (relative) are the same step


def record_path(output: str | os.PathLike = "outputs") -> Path:
    """The bench record of the output root ``output``: ``<output>/.bench.json``."""
    return Path(output) / BENCH_FILE


def entry_key(entry: dict) -> tuple[str, float]:
    """``(integrator, dt)`` of a bench entry, dt in s; an entry naming neither (an old
    single-entry file) is the default, ``("gear4", 1e-6)``."""
    return str(entry.get("integrator", DEFAULT_INTEGRATOR)), float(entry.get("dt", DEFAULT_DT))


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
        _, dt = entry_key(entry)
    except (TypeError, ValueError):
        return False
    return math.isfinite(dt) and dt > 0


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
    """Whether two time steps (s) are the same step, up to float round-off."""
    return math.isclose(a, b, rel_tol=_DT_RTOL, abs_tol=0.0)


def merge_entry(entries: list[dict], entry: dict) -> list[dict]:
    """``entries`` with ``entry`` in place of the one of the same integrator and step (or
    appended); every entry named by its ``integrator`` and ``dt`` explicitly."""
    integ, dt = entry_key(entry)
    out = []
    for e in entries:
        k = entry_key(e)
        if k[0] == integ and same_step(k[1], dt):
            continue
        out.append({**e, "integrator": k[0], "dt": k[1]})
    out.append({**entry, "integrator": integ, "dt": dt})
    return sorted(out, key=entry_key)


def save_entry(output: str | os.PathLike, entry: dict, log=print) -> tuple[Path, int]:
    """Add one bench result to ``<output>/.bench.json`` (written atomically), replacing the
    entry of the same integrator and step and keeping the others.

    Parameters
    ----------
    output : path-like
        The output root.
    entry : dict
        A :func:`workflow.bench.run_bench` result (``integrator``, ``dt`` in s,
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


def select_entry(entries: list[dict], integrator: str, dt: float) -> tuple[dict | None, bool]:
    """The entry for ``integrator`` at step ``dt``: the exact one, else the one of the same
    integrator with the nearest step (ratio-wise, ties to the smaller step).

    Parameters
    ----------
    entries : list of dict
        From :func:`read_entries`.
    integrator : str
    dt : float
        Time step, s.

    Returns
    -------
    entry : dict or None
        ``None`` when no entry has that integrator.
    exact : bool
        Whether ``entry`` was measured at ``dt`` itself.
    """
    same = [e for e in entries if entry_key(e)[0] == integrator]
    for e in same:
        if same_step(entry_key(e)[1], dt):
            return e, True
    if not same:
        return None, False
    near = min(same, key=lambda e: (abs(math.log(entry_key(e)[1] / dt)), entry_key(e)[1]))
    return near, False


def describe_key(integrator: str, dt: float) -> str:
    """``gear4 at dt = 1e-06 s``: an integrator and step (s) for messages."""
    return f"{integrator} at dt = {dt:g} s"
