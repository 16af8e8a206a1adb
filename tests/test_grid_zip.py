"""Tied grid keys, ``[grid.zip]``: keys whose arrays move together as one cube dimension
(named after the first key), the others coordinates along it; combined with ``[grid]`` as a
product.  Expansion, errors, names, counting, the resolved manifest, ``hopper plan``, the
cube from synthetic task files and the design chart on a synthetic cube."""
from __future__ import annotations

import warnings

import numpy as np
import pytest
import xarray as xr

from helpers import fake_task
from helpers.synthetic import make_raw
from workflow.analysis import design_chart as dc
from workflow.report.tables import design_chart_table
from workflow.cli import main
from workflow.data.cube import build_cube, load_task_dataset
from workflow.study.study import StudyError, load_study, task_name, write_resolved

ZIP = '[grid.zip]\n"wall.mu_s" = [0.4, 0.5, 0.8]\n"wall.mu_d" = [0.3, 0.3, 0.6]\n'
PAIRS = [(0.4, 0.3), (0.5, 0.3), (0.8, 0.6)]


def _study(tmp_path, text: str, name: str = "z"):
    p = tmp_path / f"{name}.toml"
    p.write_text(text)
    return p, load_study(p)


def _reject(tmp_path, text: str, name: str = "bad") -> str:
    p = tmp_path / f"{name}.toml"
    p.write_text(text)
    with pytest.raises(StudyError) as e:
        load_study(p)
    return str(e.value)


# ------------------------------------------------------------------------------ expansion
def test_tied_keys_expand_to_one_dimension_times_the_other_keys(tmp_path):
    _, s = _study(tmp_path, "[grid]\nD = [6, 8]\nalpha = [45, 60]\n" + ZIP)
    assert s.dims == ["D", "alpha", "wall.mu_s"]
    assert s.coords["wall.mu_s"] == [0.4, 0.5, 0.8]
    assert s.tied_coords == {"wall.mu_d": ("wall.mu_s", [0.3, 0.3, 0.6])}
    ts = s.tasks()
    assert s.n_tasks == len(ts) == 2 * 2 * 3                       # not 2 x 2 x 3 x 3
    assert [(t.params["hopper.D"], t.params["hopper.alpha"],
             t.params["wall.mu_s"], t.params["wall.mu_d"]) for t in ts] == \
        [(d, a, ms, md) for d in (6.0, 8.0) for a in (45.0, 60.0) for ms, md in PAIRS]
    assert all(set(t.coords) == {"D", "alpha", "wall.mu_s"} for t in ts)
    assert ts[0].tied == {"wall.mu_d": ("wall.mu_s", 0.3)}
    assert ts[0].name.startswith("D6_alpha45_mu_s0.4_mu_d0.3-")
    assert ts[-1].name.startswith("D8_alpha60_mu_s0.8_mu_d0.6-")
    assert len({t.name for t in ts}) == 12 and len({t.params["seed"] for t in ts}) == 12


def test_zip_alone_with_replicas_and_nested_keys(tmp_path):
    _, s = _study(tmp_path, "replicas = 2\n[grid.zip]\nwall.mu_s = [0.4, 0.8]\n"
                            "wall.mu_d = [0.3, 0.6]\n")
    assert s.dims == ["wall.mu_s", "replica"] and s.n_tasks == len(s.tasks()) == 4
    assert [t.name.split("-")[0] for t in s.tasks()] == [
        "mu_s0.4_mu_d0.3_rep0", "mu_s0.4_mu_d0.3_rep1", "mu_s0.8_mu_d0.6_rep0",
        "mu_s0.8_mu_d0.6_rep1"]


def test_three_tied_keys_and_shorthands(tmp_path):
    _, s = _study(tmp_path, "[grid.zip]\nD = [6, 8]\nalpha = [45, 60]\n"
                            '"grains.count" = [300, 400]\n')
    assert s.dims == ["D"]
    assert s.tied_coords == {"alpha": ("D", [45.0, 60.0]), "grains.count": ("D", [300, 400])}
    assert [(t.params["hopper.D"], t.params["hopper.alpha"], t.params["grains.count"])
            for t in s.tasks()] == [(6.0, 45.0, 300), (8.0, 60.0, 400)]


def test_only_the_first_key_needs_distinct_values(tmp_path):
    _, s = _study(tmp_path, ZIP)                  # wall.mu_d repeats 0.3: fine
    assert len(s.tasks()) == 3


def test_max_tasks_counts_the_zip_as_one_axis(tmp_path):
    _, s = _study(tmp_path, "[grid]\nD = [6, 8]\n" + ZIP + "[execution]\nmax_tasks = 6\n")
    assert s.n_tasks == 6
    err = _reject(tmp_path, "[grid]\nD = [6, 8]\n" + ZIP + "[execution]\nmax_tasks = 5\n")
    assert "grid: the study expands to 6 grid points × 1 replica = 6 tasks" in err


# ------------------------------------------------------------------------------ errors
def test_unequal_lengths_are_rejected_with_the_lengths(tmp_path, capsys):
    p = tmp_path / "bad.toml"
    p.write_text('[grid.zip]\n"wall.mu_s" = [0.4, 0.5, 0.8]\n"wall.mu_d" = [0.3, 0.3]\n')
    assert main(["plan", str(p)]) == 2
    err = capsys.readouterr().err
    assert err == (f"hopper: error: {p}: grid.zip: expected arrays of equal length (tied keys "
                   "move together), got wall.mu_s has 3, wall.mu_d has 2 values\n")
    assert "Traceback" not in err


@pytest.mark.parametrize("text,want", [
    ('[grid.zip]\n"wall.mu_s" = [0.4, 0.5]\n',
     "grid.zip: expected at least 2 tied keys, got 1 (wall.mu_s); a single key belongs in "
     "[grid]"),
    ("[grid.zip]\n", "grid.zip: expected at least 2 tied keys, got 0"),
    ("[grid]\nzip = [1, 2]\n", "grid.zip: expected a table [grid.zip] of tied keys"),
    ('[grid]\n"wall.mu_s" = [0.4]\n[grid.zip]\n"wall.mu_s" = [0.4, 0.5]\n'
     '"wall.mu_d" = [0.3, 0.3]\n',
     "grid.zip.wall.mu_s: wall.mu_s is both in [grid] and in [grid.zip]; expected it in one "
     "of them"),
    ('[grid]\nD = [8]\n[grid.zip]\nD = [6, 8]\nalpha = [45, 60]\n',
     "grid.zip.D: hopper.D is both in [grid] and in [grid.zip]"),
    ('[grid.zip]\n"wall.mu_z" = [0.4, 0.5]\n"wall.mu_d" = [0.3, 0.3]\n',
     "grid.zip.wall.mu_z: unknown parameter; expected D, alpha or the dotted name of a task "
     "parameter such as \"contact.mu_s\"; did you mean 'wall.mu_s'?"),
    ('[grid.zip]\n"execution.workers" = [1, 2]\nD = [6, 8]\n',
     "grid.zip.execution.workers: cannot be swept (only task parameters can)"),
    ('[grid.zip]\n"wall.mu_s" = [0.4, -0.5]\n"wall.mu_d" = [0.3, 0.3]\n',
     "grid.zip.wall.mu_s[1]: expected ≥ 0, got -0.5"),
    ('[grid.zip]\n"wall.mu_s" = [0.4, 0.5]\n"wall.mu_d" = [0.3, "x"]\n',
     "grid.zip.wall.mu_d[1]: expected a number (≥ 0), got string 'x'"),
    ('[grid.zip]\n"wall.mu_s" = [0.4, 0.5]\n"wall.mu_d" = 0.3\n',
     "grid.zip.wall.mu_d: expected an array of values, e.g. wall.mu_d = [0.6], got float 0.3"),
    ('[grid.zip]\n"wall.mu_s" = []\n"wall.mu_d" = []\n',
     "grid.zip.wall.mu_s: expected a non-empty array of values, got []"),
    ('[grid.zip]\n"wall.mu_s" = [0.4, 0.4]\n"wall.mu_d" = [0.3, 0.2]\n',
     "grid.zip.wall.mu_s: expected distinct values, got duplicates: 0.4"),
    ('[wall]\nmu_d = 0.2\n[grid.zip]\n"wall.mu_s" = [0.4, 0.5]\n"wall.mu_d" = [0.3, 0.3]\n',
     "grid.zip.wall.mu_d: wall.mu_d is set both in [wall] and in [grid.zip]"),
    ('[grid.zip]\n"wall.mu_s" = [0.4, 0.5]\n"wall.mu_d" = [0.3, 0.6]\n',
     "grid.zip.wall.mu_d: at wall.mu_s = 0.5, wall.mu_d = 0.6: expected the wall's mu_d ≤ its "
     "mu_s = 0.5, got mu_d = 0.6"),
    ('[grid]\n"contact.mu_s" = [0.3, 0.8]\n[grid.zip]\n"contact.mu_d" = [0.2, 0.5]\n'
     '"grains.count" = [300, 400]\n',
     "grid.zip.contact.mu_d: at contact.mu_s = 0.3, contact.mu_d = 0.5: expected mu_d ≤ "
     "mu_s = 0.3, got 0.5"),
])
def test_zip_errors_name_the_field_and_what_was_expected(tmp_path, text, want):
    err = _reject(tmp_path, text)
    assert want in err, err
    assert err.startswith(str(tmp_path / "bad.toml") + ": ")


def test_cross_field_rules_check_each_pair_not_the_product(tmp_path):
    # as a product, (mu_s 0.4, mu_d 0.6) would break mu_d <= mu_s; as pairs it never occurs
    _, s = _study(tmp_path, '[grid.zip]\n"wall.mu_s" = [0.4, 0.8]\n"wall.mu_d" = [0.3, 0.6]\n')
    assert [(t.params["wall.mu_s"], t.params["wall.mu_d"]) for t in s.tasks()] == \
        [(0.4, 0.3), (0.8, 0.6)]


# ------------------------------------------------------------------------------ names, manifest
def test_task_names_are_unchanged_without_a_zip(tmp_path):
    # the names main gave before [grid.zip] existed
    _, tiny = _study(tmp_path, "name = 'tiny'\nseed = 7\ndescription = 'test-suite study'\n"
                               "[grid]\nD = [6, 8]\nalpha = [60, 75]\n[grains]\ncount = 200\n"
                               "[protocol]\nsettle_time = 0.02\nduration = 0.05\n"
                               "reinsert_interval = 0.01\nsample_interval = 0.005\n"
                               "average_start = 0.01\n[bins]\nblocks = 2\n", "tiny")
    assert [t.name for t in tiny.tasks()] == [
        "D6_alpha60-1f39a1ca", "D6_alpha75-fec4430b", "D8_alpha60-33251d92",
        "D8_alpha75-f98baa63"]
    _, rich = _study(tmp_path, 'name = "rich"\nseed = 3\nreplicas = 2\n[grid]\nD = [8]\n'
                               '"contact.mu_s" = [0.8, 1.0]\n"wall.mu_d" = [0.3]\n', "rich")
    assert [t.name for t in rich.tasks()] == [
        "D8_mu_s0.8_mu_d0.3_rep0-f6915086", "D8_mu_s0.8_mu_d0.3_rep1-69adad96",
        "D8_mu_s1_mu_d0.3_rep0-29b3594f", "D8_mu_s1_mu_d0.3_rep1-b6a2aced"]
    assert all(t.tied == {} for t in rich.tasks()) and rich.zip == {}
    t = rich.tasks()[0]
    assert task_name(t.coords, t.params) == task_name(t.coords, t.params, {}) == t.name


def test_the_tied_values_do_not_enter_the_hash_twice(tmp_path):
    # the zip gives the same parameters (so hashes and seeds) as [grid] keys fixed per point
    _, z = _study(tmp_path, '[grid.zip]\n"wall.mu_s" = [0.4, 0.8]\n"wall.mu_d" = [0.3, 0.6]\n')
    _, g = _study(tmp_path, '[grid]\n"wall.mu_s" = [0.4]\n"wall.mu_d" = [0.3]\n', "g")
    assert z.tasks()[0].params == g.tasks()[0].params
    assert z.tasks()[0].name.rsplit("-", 1)[1] == g.tasks()[0].name.rsplit("-", 1)[1]


def test_resolved_manifest_round_trip(tmp_path):
    _, s = _study(tmp_path, 'replicas = 2\n[grid]\nD = [6, 8]\n[grid.zip]\n'
                            '"contact.mu_s" = [0.5, 0.8]\n"contact.mu_d" = [0.4, 0.6]\n'
                            '"wall.mu_s" = [0.45, 0.9]\n')
    text = s.to_toml()
    assert '[grid.zip]\n"contact.mu_s" = [0.5, 0.8]\n"contact.mu_d" = [0.4, 0.6]\n' \
           '"wall.mu_s" = [0.45, 0.9]\n' in text
    assert "# mu_s: tied in [grid.zip]" in text
    assert "# mu_d: the [contact] value at each grid point (swept)" in text   # the wall's
    path = write_resolved(s, tmp_path / "out" / "study.toml")
    again = load_study(path)
    assert again.zip == s.zip and again.grid == s.grid and again.dims == s.dims
    assert [(t.name, t.params, t.coords, t.tied) for t in again.tasks()] == \
        [(t.name, t.params, t.coords, t.tied) for t in s.tasks()]
    assert again.to_toml().split("\n", 3)[3] == text.split("\n", 3)[3]   # all but the source
    assert all(t.params["wall.mu_d"] == t.params["contact.mu_d"] for t in s.tasks())


def test_plan_shows_the_tasks(tmp_path, capsys):
    p, s = _study(tmp_path, "[grid]\nD = [6, 8]\n" + ZIP + "[grains]\ncount = 200\n")
    assert main(["plan", str(p), "--output", str(tmp_path / "out")]) == 0
    out = capsys.readouterr().out
    assert "6 tasks over D x wall.mu_s (0 done, 0 partial, 6 pending, 0 failed)" in out
    for t in s.tasks():
        assert t.name in out


# ------------------------------------------------------------------------------ cube
def test_cube_from_synthetic_task_files_has_one_dim_and_the_tied_coordinate(tmp_path):
    _, s = _study(tmp_path, "[grid]\nD = [6, 8]\nalpha = [60, 75]\n" + ZIP +
                            "[grains]\ncount = 200\n[protocol]\nduration = 0.05\n"
                            "average_start = 0.01\nsample_interval = 0.005\n")
    out = tmp_path / "out"
    tdir = out / s.name / "tasks"
    tdir.mkdir(parents=True)
    tasks = s.tasks()
    for i, t in enumerate(tasks):
        if i == 4:
            continue                                     # one task missing
        ds = fake_task.make_dataset(t.params, t.coords)
        if i % 2:                 # as the task function writes it; else the cube adds it
            ds = ds.assign_coords({k: (d, [v]) for k, (d, v) in t.tied.items()})
        fake_task._write(ds, tdir, t.name)
    one = load_task_dataset(tdir / f"{tasks[1].name}.nc", tasks[1], s.dims)
    assert one["wall.mu_d"].dims == ("wall.mu_s",) and one["wall.mu_d"].item() == 0.3
    cube = build_cube(s, out, derive=False)
    assert cube["task_done"].dims == ("D", "alpha", "wall.mu_s")
    assert cube["task_done"].shape == (2, 2, 3) and int(cube["task_done"].sum()) == 11
    assert "wall.mu_d" not in cube.dims and "wall.mu_d" in cube.coords
    assert cube["wall.mu_d"].dims == ("wall.mu_s",)
    assert cube["wall.mu_d"].values.tolist() == [0.3, 0.3, 0.6]
    assert cube["wall.mu_s"].values.tolist() == [0.4, 0.5, 0.8]
    assert cube["task_name"].sel(D=6.0, alpha=75.0, **{"wall.mu_s": 0.5}).item() == \
        tasks[4].name
    for t in tasks[5:7]:
        v = cube["center_sum_v"].sel(t.coords).isel(block=0, rho=0, component=0)
        assert float(v) == fake_task.expected_value(t.params)
    assert "wall.mu_d" not in cube.attrs and "wall.mu_s" not in cube.attrs
    again = xr.open_dataset(out / s.name / "cube.nc")
    assert again["wall.mu_d"].dims == ("wall.mu_s",)


def test_the_task_writer_puts_the_tied_coordinate_on_the_zip_dimension(tmp_path):
    from helpers.synthetic import hopper_result
    from workflow.run.task import config_from_params, result_to_dataset, write_atomic
    from workflow.run.taskfile import check_task_file

    _, s = _study(tmp_path, "[grid]\nD = [8]\n" + ZIP + "[grains]\ncount = 200\n")
    t = s.tasks()[2]
    ds = result_to_dataset(hopper_result(config_from_params(t.params)), t.params, t.coords,
                           t.name, t.tied)
    assert ds["wall.mu_d"].dims == ("wall.mu_s",) and ds["wall.mu_d"].values.tolist() == [0.6]
    assert ds.sizes["wall.mu_s"] == 1 and "wall.mu_d" not in ds.dims
    path = write_atomic(ds, tmp_path / f"{t.name}.nc")
    assert check_task_file(path, t) is None
    loaded = load_task_dataset(path, t, s.dims)
    assert loaded["wall.mu_d"].values.tolist() == [0.6]


def test_a_task_file_with_another_tied_value_is_refused(tmp_path):
    _, s = _study(tmp_path, ZIP)
    t = s.tasks()[0]
    ds = fake_task.make_dataset(t.params, t.coords).assign_coords(
        {"wall.mu_d": ("wall.mu_s", [0.1])})
    path = fake_task._write(ds, tmp_path, t.name)
    with pytest.raises(Exception, match="expected the tied coordinate wall.mu_d = 0.3"):
        load_task_dataset(path, t, s.dims)


# ------------------------------------------------------------------------------ design chart
def _tied_cube():
    raw = make_raw(alpha=(45.0, 60.0, 75.0), extra={"wall.mu_s": [0.2, 0.4, 0.8]})
    return raw.assign_coords({"wall.mu_d": ("wall.mu_s", [0.1, 0.3, 0.6])})


def test_design_chart_with_the_wall_friction_zipped(tmp_path):
    cube = _tied_cube()
    assert dc.wall_friction_key(cube) == "wall.mu_s"
    assert dc.tied_friction(cube, "wall.mu_s") == "wall.mu_d"
    assert dc.friction_labels(cube, "wall.mu_s") == [
        "μ_s = 0.2, μ_d = 0.1", "μ_s = 0.4, μ_d = 0.3", "μ_s = 0.8, μ_d = 0.6"]
    # Jenike's boundary takes the preferred wall friction, the tied mu_d
    assert dc.jenike_friction(cube, "wall.mu_s", [0.2, 0.3, 0.8]).tolist() == \
        pytest.approx([0.1, 0.2, 0.6])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)
        chart = dc.chart_data(cube)
        assert chart["wall.mu_d"].dims == ("wall.mu_s",)
        from workflow.figures.design_chart import figure_design_chart
        fig = figure_design_chart(cube)
        rows, md = design_chart_table(cube)
    main_ax = fig.axes[0]
    assert [t.get_text() for t in main_ax.get_yticklabels()] == \
        dc.friction_labels(cube, "wall.mu_s")
    fig.savefig(tmp_path / "chart.png")
    assert (tmp_path / "chart.png").stat().st_size > 10_000
    assert "| alpha (deg) | wall.mu_s | wall.mu_d |" in md
    assert [(r["wall.mu_s"], r["wall.mu_d"]) for r in rows[:3]] == [(0.2, 0.1), (0.4, 0.3),
                                                                    (0.8, 0.6)]


def test_design_chart_without_a_zip_is_as_before():
    cube = make_raw(alpha=(45.0, 60.0), extra={"wall.mu_d": [0.2, 0.6]})
    assert dc.tied_friction(cube, "wall.mu_d") is None
    assert dc.friction_labels(cube, "wall.mu_d") == ["μ_d = 0.2", "μ_d = 0.6"]
    assert dc.jenike_friction(cube, "wall.mu_d", [0.3]).tolist() == [0.3]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)
        from workflow.figures.design_chart import figure_design_chart
        fig = figure_design_chart(cube)
    assert fig.axes[0].get_ylabel() == "wall friction μ_d"
    assert np.isfinite(dc.chart_data(cube)["I_MF"]).any()


def test_the_run_passes_the_tied_coordinates_to_a_task_function_that_takes_them(tmp_path):
    from workflow.run.execute import _execute_task

    _, s = _study(tmp_path, ZIP)
    t = s.tasks()[1]
    seen = {}

    def fn(params, task_dir, name, progress=None, checkpoint_interval=600.0, threads=1,
           coords=None, tied=None):
        seen.update(coords=coords, tied=tied)

    _execute_task(fn, t.params, str(tmp_path), t.name, "topic", 600.0, 1, dict(t.coords),
                  dict(t.tied))
    assert seen == {"coords": {"wall.mu_s": 0.5}, "tied": {"wall.mu_d": ("wall.mu_s", 0.3)}}
    # a task function without the keyword is called as before (the cube adds the coordinate)
    _execute_task(fake_task.run_task, t.params, str(tmp_path), t.name, "topic", 600.0, 1,
                  dict(t.coords))
    assert (tmp_path / f"{t.name}.nc").exists()
