"""The compact cube (workflow.data.compact, `hopper analyze --compact`): the derived
variables of the full cube, bit for bit, without the raw sums; the accessor answers on it as
on the full cube wherever it does not need the raw sums, and says so where it does."""
from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

import workflow  # noqa: F401  (registers the accessor)
from conftest import copy_tiny_outputs
from workflow.cli import main
from workflow.data.compact import (COMPACT_ATTR, RAW_DIMS, CompactCubeError, compact_cube,
                                   is_compact, write_compact)

pytestmark = pytest.mark.slow           # the shared tiny run of the real engine

STUDY = "studies/tiny.toml"


@pytest.fixture(scope="module")
def cubes(tiny_outputs, tmp_path_factory):
    """(full cube, compact cube read back from disk, its path)."""
    root, rc = tiny_outputs
    assert rc == 0
    full = xr.load_dataset(root / "cube.nc")
    full.attrs["_full_size"] = (root / "cube.nc").stat().st_size
    path = write_compact(full, tmp_path_factory.mktemp("compact") / "tiny-compact.nc")
    return full, xr.load_dataset(path), path


def _same(a, b):
    a, b = np.asarray(a), np.asarray(b)
    assert a.shape == b.shape
    if a.dtype.kind in "fc":
        np.testing.assert_array_equal(a, b)           # NaN where NaN, else the same bits
    else:
        assert (a == b).all()


def test_it_keeps_every_derived_variable_bit_for_bit_and_drops_the_raw_ones(cubes):
    full, compact, path = cubes
    assert is_compact(compact) and not is_compact(full)
    raw = [n for n, v in full.data_vars.items() if set(v.dims) & set(RAW_DIMS)]
    assert raw and not set(raw) & set(compact.data_vars)
    assert not set(RAW_DIMS) & set(compact.dims)
    kept = [n for n in full.data_vars if n not in raw]
    assert set(kept) == set(compact.data_vars)
    for name in kept:
        _same(full[name].values, compact[name].values)
        assert compact[name].attrs.get("units") == full[name].attrs.get("units"), name
    for k in full.attrs:                            # parameters and provenance
        assert k in compact.attrs, k
    assert all(r in compact.attrs[COMPACT_ATTR] for r in raw)
    assert path.stat().st_size < 0.5 * full.attrs["_full_size"]


def test_the_accessor_gives_the_full_cubes_answers(cubes):
    full, compact, _ = cubes
    for method in ("profiles", "window", "imf", "exponents", "flow_rate"):
        a, b = getattr(full.hopper, method)(), getattr(compact.hopper, method)()
        for name in a.data_vars:
            _same(a[name].values, b[name].values)
    _same(full.hopper.field().values, compact.hopper.field().values)
    _same(full.hopper.ilmf().values, compact.hopper.ilmf().values)
    derived = compact.hopper.derive()
    for name in ("I_MF", "exponent_wall", "flow_rate", "fit_rho_max"):
        _same(derived[name].values, full[name].values)


def _first_known_run(case) -> tuple[float, float]:
    """The first run of consecutive bins where both profiles and their errors are known."""
    known = (case.v_center.notnull() & case.v_wall.notnull() & case.v_center_err.notnull()
             & case.v_wall_err.notnull()).values
    rho = case.rho.values
    if not known.any():
        return np.nan, np.nan
    i = int(np.argmax(known))
    j = i
    while j + 1 < known.size and known[j + 1]:
        j += 1
    return float(rho[i]), float(rho[j])


def test_a_window_of_ones_own_gives_the_same_index_with_a_propagated_error(cubes):
    """A window per case (the tiny beds have no default window): the first run of bins with
    known errors. I_MF is the full cube's; its error is propagated from the per-bin errors,
    recomputed here by hand."""
    full, compact, _ = cubes
    grid = full["task_done"]
    bounds = np.full(grid.shape + (2,), np.nan)
    for idx in np.ndindex(grid.shape):
        sel = {d: grid[d].values[i] for d, i in zip(grid.dims, idx)}
        bounds[idx] = _first_known_run(compact.sel(sel).sel(profile="grid"))
    lo = xr.DataArray(bounds[..., 0], dims=grid.dims, coords=grid.coords)
    hi = xr.DataArray(bounds[..., 1], dims=grid.dims, coords=grid.coords)
    a, b = full.hopper.imf(lo, hi), compact.hopper.imf(lo, hi)
    np.testing.assert_allclose(b["I_MF"], a["I_MF"], rtol=1e-12)
    assert "propagated" in b["I_MF_err"].attrs["long_name"]
    assert "batch means" in a["I_MF_err"].attrs["long_name"]
    checked = 0
    for idx in np.ndindex(grid.shape):
        sel = {d: grid[d].values[i] for d, i in zip(grid.dims, idx)}
        case = compact.sel(sel).sel(profile="grid")
        inside = (case.rho >= lo.sel(sel)) & (case.rho <= hi.sel(sel))
        if int(inside.sum()) < 1:
            continue
        rel2 = 0.0
        for band in ("center", "wall"):
            v = case[f"v_{band}"].where(inside, drop=True)
            e = case[f"v_{band}_err"].where(inside, drop=True)
            rel2 += (np.sqrt(float((e ** 2).sum())) / v.size / float(v.mean())) ** 2
        want = float(b["I_MF"].sel(sel).sel(profile="grid")) * np.sqrt(rel2)
        got = float(b["I_MF_err"].sel(sel).sel(profile="grid"))
        np.testing.assert_allclose(got, want, rtol=1e-10)
        checked += 1
    assert checked >= 2
    ea, eb = full.hopper.exponents(lo, hi), compact.hopper.exponents(lo, hi)
    np.testing.assert_allclose(eb["exponent_wall"], ea["exponent_wall"], rtol=1e-9)


def test_pooling_needs_the_full_cube_and_says_so(cubes):
    _, compact, _ = cubes
    with pytest.raises(CompactCubeError, match="full cube"):
        compact.assign_coords(replica=0).expand_dims("replica").hopper.pool("replica")
    assert compact_cube(compact).equals(compact)    # compacting twice changes nothing


def test_hopper_analyze_writes_it_and_never_replaces_another_file(tiny_outputs, tmp_path,
                                                                  capsys):
    root = copy_tiny_outputs(tiny_outputs, tmp_path / "out")
    target = tmp_path / "tiny-compact.nc"
    args = ["analyze", STUDY, "--output", str(root.parent), "--compact", str(target)]
    assert main(args) == 0
    assert is_compact(xr.load_dataset(target))
    assert "compact cube" in capsys.readouterr().out
    assert main(args) == 0                          # its own compact cube: written again
    mine = tmp_path / "mine.nc"
    xr.Dataset({"x": ("a", [1.0])}).to_netcdf(mine)
    before = mine.read_bytes()
    args[-1] = str(mine)
    assert main(args) == 2
    assert "is not a compact cube" in capsys.readouterr().err
    assert mine.read_bytes() == before
    with pytest.raises(ValueError, match="is not a compact cube"):   # the Python API too
        write_compact(xr.load_dataset(target), mine)
    assert mine.read_bytes() == before
    args[-1] = str(tmp_path / "cube.txt")
    assert main(args) == 2
    assert "ending in .nc" in capsys.readouterr().err
