"""benchmarks/compare_lammps.py without LAMMPS: a discharge window with fewer than 3 samples
has no rate, and the report (printed and stored in the JSON) says "–" instead of crashing."""
import importlib.util
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "compare_lammps.py"


@pytest.fixture(scope="module")
def cl():
    spec = importlib.util.spec_from_file_location("compare_lammps", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_rate_needs_three_samples(cl):
    t, m = [0.0, 0.1, 0.2, 0.3], [0.0, 0.1, 0.2, 0.3]
    assert cl.discharge_rate(t, m, 0.0) == pytest.approx(1.0)
    assert cl.discharge_rate(t, m, 0.25) is None            # --rate-from past most samples
    assert cl.fmt_rate(None) == "–" and cl.fmt_rate(1.23456) == "1.2346"


def test_report_with_a_missing_rate(cl):
    out = {"grains": 1000, "machine": {"cpu": "test", "cores": 2}, "load_before": None,
           "load_after": None, "lammps_version": 0, "hopperflow_version": "0", "repeats": 0,
           "steps": 1, "engines": [], "flow_time": 0.01, "rate_from": 0.5,
           "discharge": {"gear4": {"rate": None, "grains_window": 0.0, "wall_s": 1.0},
                         "granular": {"rate": 0.5, "grains_window": 3.0, "wall_s": 2.0}}}
    text = cl.report(out)
    assert "| hopperflow gear4 | – |" in text and "| LAMMPS granular | 0.5000 |" in text
