"""The ``hopper`` accessor on xarray datasets: ``cube.hopper.profiles()`` and friends.

Importing :mod:`workflow` registers it.  Each method computes from the raw sums and counts
when the dataset has them (so a new window or a subset recombines exactly), else it returns
the derived variables already stored in the dataset.

It works on both shapes: along ``rho`` for a cone, along ``height`` for a silo (the profile
coordinate, :func:`workflow.analysis.profile_dim`); "rho" below stands for either, and the
window bounds ``rho_min``, ``rho_max`` (m) are on that coordinate.
"""

from __future__ import annotations

import xarray as xr

from .. import analysis
from ..analysis.window import window_variables

__all__ = ["HopperAccessor"]


@xr.register_dataset_accessor("hopper")
class HopperAccessor:
    """Analysis of a hopperflow per-task dataset or cube (``ds.hopper``).

    Examples
    --------
    >>> cube = xr.open_dataset("outputs/paper/cube.nc")          # doctest: +SKIP
    >>> cube.hopper.imf(rho_min=0.1, rho_max=0.2).I_MF            # doctest: +SKIP
    """

    def __init__(self, ds: xr.Dataset):
        self._ds = ds

    def _raw(self, *bands: str) -> bool:
        return all(analysis.has_raw(self._ds, b) for b in bands)

    def _stored(self, names: list[str]) -> xr.Dataset:
        missing = [n for n in names if n not in self._ds]
        if missing:
            raise KeyError(f"dataset has neither the raw sums nor {', '.join(missing)}")
        return self._ds[names]

    def derive(self, rho_min=None, rho_max=None) -> xr.Dataset:
        """The dataset with every user-facing variable added (:func:`analysis.derive`)."""
        return analysis.derive(self._ds, rho_min, rho_max)

    def profiles(self) -> xr.Dataset:
        """v_center, v_wall (m s-1), their errors and counts, I_LMF, dims (grid..., rho)."""
        return analysis.profiles(self._ds)

    def ilmf(self) -> xr.DataArray:
        """Local mass flow index I_LMF(rho) = v_w / v_c (1), dims (grid..., rho); its error
        ``I_LMF_err`` is in :meth:`profiles`."""
        if self._raw("center", "wall") or "I_LMF" not in self._ds:
            return analysis.profiles(self._ds)["I_LMF"]
        return self._ds["I_LMF"]

    def window(self) -> xr.Dataset:
        """The default rho window (m): ``fit_rho_min``, ``fit_rho_max``, and where known the
        top of the dense bed ``dense_rho_max`` (m) and ``window_note`` (str: why a case has
        no window), dims (grid..., [profile]) (:func:`analysis.window.window_variables`); a silo's
        ``fit_height_min``, ``fit_height_max``, ``dense_height_max``."""
        return window_variables(self._ds)

    def imf(self, rho_min=None, rho_max=None) -> xr.Dataset:
        """Classic index I_MF, ``I_MF_err`` and the ``mass_flow`` flag over a rho window (m).

        With no window and no raw sums, the stored values are returned."""
        if rho_min is None and rho_max is None and not self._raw("center", "wall") \
                and "I_MF" in self._ds:
            return self._stored(["I_MF", "I_MF_err", "mass_flow"])
        return analysis.mass_flow_index(self._ds, rho_min, rho_max)

    def imf_scan(self, widths=None, positions=None) -> xr.DataArray:
        """I_MF over windows [position, position + width] (m), dims (grid..., width,
        position) (:func:`analysis.imf_window_scan`)."""
        return analysis.imf_window_scan(self._ds, widths, positions)

    def exponents(self, rho_min=None, rho_max=None) -> xr.Dataset:
        """Power-law exponents n (v ~ rho^-n) of both profiles with errors, dims (grid...)."""
        names = ["exponent_center", "exponent_center_err", "exponent_wall", "exponent_wall_err"]
        if rho_min is None and rho_max is None and not self._raw("center", "wall") \
                and all(n in self._ds for n in names):
            return self._ds[names]
        return analysis.exponents(self._ds, rho_min, rho_max)

    def flow_rate(self) -> xr.Dataset:
        """Mass flow rate ``flow_rate`` and ``flow_rate_err`` (kg s-1), dims (grid...)."""
        if "discharged_mass" not in self._ds and "flow_rate" in self._ds:
            return self._stored(["flow_rate", "flow_rate_err"])
        return analysis.flow_rate(self._ds)

    def beverloo(self) -> xr.Dataset:
        """Beverloo fit of the flow rate over D: C, k, errors, per other grid point."""
        rates = self.flow_rate()
        return analysis.beverloo_fit(rates.assign_attrs(self._ds.attrs).assign_coords(
            {k: v for k, v in self._ds.coords.items() if k in rates.dims}))

    def field(self) -> xr.DataArray:
        """The meridional speed map ``speed_field`` (m s-1), dims (grid..., r, z)."""
        if self._raw("field"):
            return analysis.speed_field(self._ds)["speed_field"]
        return self._stored(["speed_field"])["speed_field"]

    def pool(self, dim: str = "replica") -> xr.Dataset:
        """Replicas (or another grid dim) pooled into blocks (:func:`analysis.pool`).

        Needs the raw per-block sums: on a compact cube (:mod:`workflow.data.compact`) it
        raises :class:`~workflow.data.compact.CompactCubeError`."""
        from .compact import CompactCubeError, is_compact

        if is_compact(self._ds) and dim in self._ds.dims:
            raise CompactCubeError(
                f"pooling {dim!r} needs the raw per-block sums, which a compact cube leaves "
                "out: open the study's full cube (outputs/<study>/cube.nc) instead")
        return analysis.pool(self._ds, dim)
