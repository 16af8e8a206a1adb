"""``hopper bench`` runs the integrator and step it is asked for and reports them."""
import json

import pytest

from workflow import bench


def _bench(tmp_path, monkeypatch, capsys, *flags):
    monkeypatch.setenv("HOPPERFLOW_CACHE", str(tmp_path / "cache"))
    rc = bench.main(["--grains", "150", "--steps", "20", "--repeats", "2", "--json",
                     "--output", str(tmp_path), *flags])
    assert rc == 0
    return json.loads(capsys.readouterr().out)


def test_bench_runs_the_requested_integrator_and_step(tmp_path, monkeypatch, capsys):
    res = _bench(tmp_path, monkeypatch, capsys, "--integrator", "implicit", "--dt", "2e-5")
    assert res["integrator"] == "implicit" and res["dt"] == 2e-5
    assert res["simulated_s_per_wall_s"] == pytest.approx(
        res["particle_steps_per_s"] * 2e-5 / 150, rel=1e-12)
    assert res["dashpot_sweeps_max"] >= 1                   # the implicit solve ran
    saved = json.loads((tmp_path / ".bench.json").read_text())
    assert saved["integrator"] == "implicit"
    res = _bench(tmp_path, monkeypatch, capsys, "--integrator", "verlet", "--dt", "5e-6")
    assert res["integrator"] == "verlet" and res["dashpot_sweeps_max"] == 0


@pytest.mark.parametrize("flags", [["--dt", "0"], ["--dt", "-1e-6"], ["--integrator", "rk4"]])
def test_bench_rejects_bad_flags(flags, capsys):
    with pytest.raises(SystemExit) as e:
        bench.main(flags)
    assert e.value.code == 2
