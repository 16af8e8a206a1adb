"""``hopper export``: the done tasks of the tiny study (task files of the real writer from
synthetic results, no simulation) as VTK files, read back with a tiny XML parse
(tests/vtkread.py); never overwriting without --force; a clear exit 2 without pyevtk."""
from __future__ import annotations

import importlib.util
import sys

import numpy as np
import pytest
import xarray as xr

from helpers.synthetic import hopper_result
from helpers.vtkread import read_vtk_xml
from workflow.analysis import speed_field
from workflow.cli import main
from workflow.run.task import config_from_params, result_to_dataset, write_atomic
from workflow.study.study import load_study

STUDY = "studies/tiny.toml"
needs_pyevtk = pytest.mark.skipif(importlib.util.find_spec("pyevtk") is None,
                                  reason="the optional 'vtk' extra (pyevtk) is not installed")
NR, NZ, NG = 4, 6, 40


@pytest.fixture
def done(tmp_path):
    """The tiny study with two of its four tasks done: (output root, done tasks, pending)."""
    study = load_study(STUDY)
    tasks = study.tasks()
    rng = np.random.default_rng(5)
    for t in (tasks[0], tasks[3]):
        cfg = config_from_params(t.params)
        field_n = rng.integers(0, 4, (cfg.n_blocks, NR, NZ)).astype(float)
        field_n[:, -1, -1] = 0.0                      # a cell without samples: NaN speed
        res = hopper_result(
            cfg, nr=NR, nz=NZ, ng=NG, r_edges=np.linspace(0.0, 0.04, NR + 1),
            z_edges=np.linspace(0.01, 0.13, NZ + 1), field_n=field_n,
            field_sum_v=rng.normal(0.0, 0.1, field_n.shape + (3,)) * field_n[..., None],
            final_position=rng.uniform(-0.05, 0.1, (NG, 3)),
            final_velocity=rng.normal(0.0, 0.2, (NG, 3)),
            grain_radius=rng.uniform(0.0045, 0.0055, NG))
        write_atomic(result_to_dataset(res, t.params, t.coords, t.name),
                     tmp_path / "tiny" / "tasks" / f"{t.name}.nc")
    return tmp_path, [tasks[0], tasks[3]], tasks[1]


def _export(out, *more):
    return main(["export", STUDY, "--output", str(out), *more])


@needs_pyevtk
def test_the_files_read_back_as_the_task_files_hold_them(done):
    out, tasks, _ = done
    assert _export(out) == 0
    folder = out / "tiny" / "export"
    assert sorted(p.name for p in folder.iterdir()) == sorted(
        f"{t.name}{suffix}" for t in tasks for suffix in (".grains.vtu", ".field.vtr"))
    for t in tasks:
        ds = xr.load_dataset(out / "tiny" / "tasks" / f"{t.name}.nc").squeeze(drop=True)
        root, a = read_vtk_xml(folder / f"{t.name}.grains.vtu")
        assert root.get("type") == "UnstructuredGrid"
        np.testing.assert_array_equal(a["Points/points"], ds["final_position"].values)
        np.testing.assert_array_equal(a["PointData/radius"], ds["grain_radius"].values)
        np.testing.assert_array_equal(a["PointData/velocity"], ds["final_velocity"].values)
        np.testing.assert_allclose(a["PointData/speed"],
                                   np.linalg.norm(ds["final_velocity"].values, axis=1),
                                   rtol=1e-6)
        assert (a["Cells/types"] == 1).all() and a["Cells/connectivity"].tolist() == \
            list(range(NG))                                       # one vertex per grain

        root, a = read_vtk_xml(folder / f"{t.name}.field.vtr")
        assert root.get("type") == "RectilinearGrid"
        assert root.find("RectilinearGrid").get("WholeExtent").split() == \
            ["0", str(NR), "0", "0", "0", str(NZ)]
        np.testing.assert_allclose(a["Coordinates/x_coordinates"], np.linspace(0.0, 0.04, NR + 1))
        np.testing.assert_array_equal(a["Coordinates/y_coordinates"], [0.0])
        np.testing.assert_allclose(a["Coordinates/z_coordinates"],
                                   np.linspace(0.01, 0.13, NZ + 1))
        want = speed_field(ds)
        for name in ("speed_field", "n_field"):
            got = a[f"CellData/{name}"].reshape(NZ, NR).T          # VTK: x (= r) fastest
            np.testing.assert_array_equal(got, want[name].transpose("r", "z").values)
        assert np.isnan(a["CellData/speed_field"]).sum() >= 1


@needs_pyevtk
def test_an_existing_file_is_replaced_only_with_force(done, capsys):
    out, tasks, _ = done
    folder = out / "tiny" / "export"
    folder.mkdir(parents=True)
    mine = folder / f"{tasks[1].name}.field.vtr"
    mine.write_text("the user's own file")
    assert _export(out) == 2
    err = capsys.readouterr().err
    assert "--force" in err and str(mine) in err
    assert mine.read_text() == "the user's own file"
    assert sorted(p.name for p in folder.iterdir()) == [mine.name]  # nothing written
    assert _export(out, "--force") == 0
    assert mine.read_bytes().startswith(b'<?xml version="1.0"?>')
    assert len(list(folder.iterdir())) == 4
    assert not list(folder.glob(".*"))                # no temporary file left behind


@needs_pyevtk
def test_one_task_an_unknown_one_a_pending_one_and_none_done(done, capsys, tmp_path_factory):
    out, tasks, pending = done
    assert _export(out, "--task", tasks[0].name) == 0
    assert sorted(p.name for p in (out / "tiny" / "export").iterdir()) == [
        f"{tasks[0].name}.field.vtr", f"{tasks[0].name}.grains.vtu"]
    capsys.readouterr()
    assert _export(out, "--task", tasks[0].name[:-1]) == 2
    assert f"did you mean {tasks[0].name!r}" in capsys.readouterr().err
    assert _export(out, "--task", pending.name) == 2
    assert "not done" in capsys.readouterr().err
    assert _export(tmp_path_factory.mktemp("empty")) == 2
    assert "run `hopper run studies/tiny.toml` first" in capsys.readouterr().err


def test_without_pyevtk_export_exits_2_naming_the_extra(done, capsys, monkeypatch):
    out, _, _ = done
    monkeypatch.setitem(sys.modules, "pyevtk", None)      # `import pyevtk` fails
    assert _export(out) == 2
    err = capsys.readouterr().err
    assert "hopperflow[vtk]" in err and "pyevtk" in err and "Traceback" not in err
    assert not (out / "tiny" / "export").exists()


@needs_pyevtk
def test_a_task_file_without_the_snapshot_gives_its_map_and_says_so(done, capsys):
    out, tasks, _ = done
    path = out / "tiny" / "tasks" / f"{tasks[0].name}.nc"
    xr.load_dataset(path).drop_vars(["final_position", "final_velocity",
                                     "grain_radius"]).to_netcdf(path)
    assert _export(out, "--task", tasks[0].name) == 0
    assert [p.name for p in (out / "tiny" / "export").iterdir()] == \
        [f"{tasks[0].name}.field.vtr"]
    assert "grains.vtu not written: the task file has no final grain positions" in \
        capsys.readouterr().err
