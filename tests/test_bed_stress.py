"""Janssen's factors from the contact stress (workflow.analysis.bed_stress) on a synthetic bed
that obeys Janssen's slice balance exactly: sigma_zz = rho_b g lambda (1 - exp(-d/lambda)),
sigma_w = K sigma_zz, the wall's vertical friction mu_mob sigma_w, lambda = D_s/(4 mu_mob K)."""
import math

import numpy as np
import pytest

from workflow.analysis.bed_stress import MIN_STRESS_CONTACTS, bed_stress_measures

D_S, K, K_DIR, MU_MOB, MU_W, RHO_B, G = 0.15, 0.6, 0.45, 0.3, 0.8, 4900.0, 10.0
LAM = D_S / (4 * MU_MOB * K)
DH = 0.01


def bed(noise=0.0, seed=0):
    rng = np.random.default_rng(seed)
    depth = np.arange(0.005, 0.45, DH)
    szz = RHO_B * G * LAM * -np.expm1(-depth / LAM) * (1 + noise * rng.standard_normal(depth.size))
    sw = K * szz
    fn = sw * 2 * math.pi * (D_S / 2) * DH
    return dict(depth=depth, use=np.ones(depth.size, bool), sigma_zz=szz, sigma_rr=K_DIR * szz,
                sigma_w=sw, stress_contacts=np.full(depth.size, 200.0), wall_fn=fn,
                wall_ft_z=MU_MOB * fn, wall_ft=1.5 * MU_MOB * fn)


def test_the_factors_of_an_exact_janssen_bed():
    b = bed()
    out = bed_stress_measures(**b, silo_diameter=D_S, mu_wall=MU_W)
    assert out.K_wall == pytest.approx(K, rel=1e-12)
    assert out.K_direct == pytest.approx(K_DIR, rel=1e-12)
    assert out.mu_mobilised == pytest.approx(MU_MOB, rel=1e-12)
    assert out.ft_ratio == pytest.approx(1.5 * MU_MOB, rel=1e-12)
    assert out.length_predicted == pytest.approx(D_S / (4 * MU_W * K), rel=1e-12)
    assert out.length_mobilised == pytest.approx(LAM, rel=1e-12)       # the bed's own
    assert out.vertical_length == pytest.approx(LAM, rel=1e-6)
    assert out.vertical_sigma_inf == pytest.approx(RHO_B * G * LAM, rel=1e-6)
    assert out.n == b["depth"].size and out.vertical_note == "ok"


def test_noise_gives_errors_that_cover_the_truth():
    out = bed_stress_measures(**bed(noise=0.03, seed=3), silo_diameter=D_S, mu_wall=MU_W)
    # K and mu_mob are ratios of one bin's numbers: the noise cancels; the fit feels it
    assert out.K_wall == pytest.approx(K, rel=1e-12)
    assert abs(out.vertical_length - LAM) < 4 * out.vertical_length_err


def test_bins_with_too_few_contacts_or_outside_the_window_are_left_out():
    b = bed()
    b["sigma_w"] = b["sigma_w"].copy()
    b["sigma_w"][:5] *= 3.0                              # wrong, but not used:
    b["use"][:3] = False                                 # outside the window
    b["stress_contacts"][3:5] = MIN_STRESS_CONTACTS - 1  # too few contacts
    out = bed_stress_measures(**b, silo_diameter=D_S, mu_wall=MU_W)
    assert out.K_wall == pytest.approx(K, rel=1e-12)
    assert out.n == b["depth"].size - 5


def test_no_friction_means_no_janssen_length():
    b = bed()
    b["wall_ft_z"] = 0.0 * b["wall_ft_z"]
    out = bed_stress_measures(**b, silo_diameter=D_S, mu_wall=MU_W)
    assert out.mu_mobilised == 0.0 and out.length_mobilised == math.inf


def test_shapes_are_checked():
    b = bed()
    b["wall_ft"] = b["wall_ft"][:-1]
    with pytest.raises(ValueError, match="wall_ft"):
        bed_stress_measures(**b, silo_diameter=D_S, mu_wall=MU_W)
