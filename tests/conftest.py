"""Shared fixtures of the workflow tests.

The helpers are the package ``tests/helpers`` (``from helpers import fake_task``): pytest puts
``tests/`` on the path of the modules it collects, and ``pyproject.toml`` adds ``benchmarks/``
(``[tool.pytest.ini_options] pythonpath``), so that the tests import its maintained tools
(``compare_lammps``, ``peers``, ``peer_profiles``, ``converge``) by name: a tool that cannot
be imported fails its tests. Spawned dask workers inherit that path; processes started
anew (``dask worker``, a ``hopper`` subprocess naming ``helpers.fake_task:run_task``) are
given it in ``PYTHONPATH``, set here for the session.
"""
from __future__ import annotations

import logging
import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TESTS = ROOT / "tests"
_old = [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]
os.environ["PYTHONPATH"] = os.pathsep.join(
    [str(TESTS), str(ROOT)] + [p for p in _old if p not in (str(TESTS), str(ROOT))])


@pytest.fixture(scope="session")
def tiny_outputs(tmp_path_factory):
    """``hopper run studies/tiny.toml`` with the real engine, once per test session:
    ``(the study's output folder, the exit code)``. Tests that change the folder work on a
    copy (:func:`copy_tiny_outputs`)."""
    from workflow.cli import main

    out = tmp_path_factory.mktemp("tiny-outputs")
    rc = main(["run", str(ROOT / "studies" / "tiny.toml"), "--output", str(out),
               "--workers", "2"])
    return out / "tiny", rc


def copy_tiny_outputs(tiny_outputs, where: Path) -> Path:
    """A copy of the shared tiny run's output folder under ``where``: ``where/tiny``."""
    import shutil

    root, _ = tiny_outputs
    return Path(shutil.copytree(root, where / "tiny", symlinks=True))


@pytest.fixture(scope="session")
def dask_client():
    """One LocalCluster (2 processes x 1 thread) shared by the execution tests."""
    from distributed import Client, LocalCluster

    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                           dashboard_address=":0", silence_logs=logging.CRITICAL)
    client = Client(cluster)
    try:
        yield client
    finally:
        client.close()
        cluster.close()


TINY = """
name = "{name}"
seed = 7
{top}

[grid]
D = [6, 8]
alpha = [60, 75]
{grid}

[grains]
count = {count}

[protocol]
settle_time = 0.02
duration = 0.05
reinsert_interval = 0.01
sample_interval = 0.005
average_start = 0.01

[execution]
workers = 2
retries = {retries}
checkpoint_interval = 5.0
"""


@pytest.fixture
def make_study(tmp_path):
    """make_study(name="t", count=200, retries=1, grid="", top="") -> path of a tiny study."""
    def make(name: str = "t", count: int = 200, retries: int = 1, grid: str = "",
             top: str = "", text: str | None = None) -> Path:
        p = tmp_path / f"{name}.toml"
        p.write_text(text if text is not None else
                     TINY.format(name=name, count=count, retries=retries, grid=grid, top=top))
        return p
    return make
