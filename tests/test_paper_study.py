"""benchmarks/paper_study.py without a study run: the half-window check against known
halves, clogged cases without profile numbers, unfinished cases listed, and the
trend lines carrying the rows' numbers."""
import numpy as np
import xarray as xr

import paper_study


def _row(D, alpha, profile="grid", stopped=np.nan, **values):
    row = {"D": float(D), "alpha": float(alpha), "profile": profile,
           "average": "mean velocity", "n_center": 2.0, "n_center_err": 0.05, "n_wall": 2.1,
           "n_wall_err": 0.05, "I_MF": 0.7, "I_MF_err": 0.02, "I_LMF_low": 0.8,
           "I_LMF_top": 0.95, "W": 3.0, "W_err": 0.1, "flow_stopped_at": stopped}
    row.update(values)
    return row


def _halves():
    """Every quantity 4 over the first half and 9 over the second, on D x alpha."""
    def const(v):
        return xr.Dataset({q: (("D", "alpha"), np.full((2, 1), v))
                           for q, _, _ in paper_study.HALF_QUANTITIES},
                          coords={"D": [8.0, 24.0], "alpha": [60.0]})
    return const(4.0), const(9.0), (1.0, 5.5, 10.0)


def test_half_window_compares_the_two_halves_in_sigma():
    rows = [_row(8, 60), _row(24, 60, I_MF_err=0.0)]
    lines = paper_study.half_window_lines(*_halves(), rows)
    assert "1–5.5 s → 5.5–10 s" in lines[0]
    d8 = next(line for line in lines if line.startswith("| 8 |"))
    # I_MF: 4 → 9 with an error of 0.02: -5 / 0.04 = -125 sigma; the exponents' 0.05: -50
    assert "4.000 → 9.000 (-125.0)" in d8 and d8.count("(-50.0)") == 2
    d24 = next(line for line in lines if line.startswith("| 24 |"))
    assert d24.endswith("4.000 → 9.000 |")           # no error, no sigma
    assert paper_study.half_window_lines(*_halves(), [_row(8, 60, stopped=1.5)]) == []


def test_markdown_blanks_a_clogged_case_and_lists_the_unfinished_ones():
    rows = [_row(6, 45, stopped=1.56, W=0.0, W_err=0.03), _row(8, 60, I_MF=0.612,
                                                              I_MF_err=0.011)]
    md = paper_study.markdown("paper-fast", rows, [(12.0, 60.0)])
    clogged = next(line for line in md.splitlines() if line.startswith("| 6 | 45 |"))
    assert "clogged at 1.56 s" in clogged and clogged.count("| – ") == 5
    assert "0.00(3)" in clogged                           # W stays
    flowing = next(line for line in md.splitlines() if line.startswith("| 8 | 60 |"))
    assert "0.612(11)" in flowing and "fig" in flowing    # the paper's statement for D = 8R
    assert "Not finished yet: D = 12R α = 60°." in md
    trend = [line for line in md.splitlines() if line.startswith("- I_MF against D")]
    assert trend and "D = 8R: 0.612(11)" in trend[0] and "D = 6R" not in trend[0]


def test_trends_name_the_large_orifice_slopes_and_the_angles_at_d8():
    rows = [_row(8, 45, I_LMF_low=0.5, I_LMF_top=0.2), _row(8, 60), _row(16, 60, n_center=1.9,
                                                                        n_wall=2.3),
            _row(24, 60, stopped=2.0)]
    lines = paper_study.trends(rows)
    slopes = next(line for line in lines if line.startswith("- n centre against n wall"))
    assert "D = 16R: 1.90(5) against 2.30(5)" in slopes and "24R" not in slopes
    angles = next(line for line in lines if line.startswith("- I_LMF low → top against α"))
    assert "α = 45°: 0.500 → 0.200" in angles and "α = 60°: 0.800 → 0.950" in angles


def test_summary_has_a_line_per_case_with_the_second_half_and_the_paper():
    first, second, times = _halves()
    rows = [_row(6, 45, stopped=1.56, W=0.0, W_err=0.03), _row(8, 60), _row(8, 60, "band"),
            _row(24, 60)]
    lines = paper_study.summary_lines(rows, second, times)
    assert "n wall, 5.5–10 s" in lines[0] and len(lines) == 2 + 3      # the band row left out
    clogged, d8, d24 = lines[2:]
    assert clogged.startswith("| 6R, 45° | clogged 1.56 s after the opening | – | – | – | – |")
    assert "| 0.00(3) |" in clogged
    assert d8 == ("| 8R, 60° | flowing | 2.00(5) | 2.10(5) | 9.00 | 0.70(2) | 0.80 → 0.95 "
                  "| 3.00(10) | I_LMF ≈ 0.8 → 1; I_MF 0.71–0.77 |")
    assert "I_LMF flat ≈ 0.65" in d24
    assert "n wall, " not in paper_study.summary_lines(rows)[0]          # without the halves
    later = paper_study.summary_lines(rows, second, times, missing=[(16.0, 60.0)])
    assert later[4] == ("| 16R, 60° | not run yet | – | – | – | – | – | – | "
                        "v_c above v_w, same slopes; I_MF 0.71–0.77 |")


def test_against_reads_another_studys_tables_and_gives_z(tmp_path):
    """--against: the other study's exponents, I_MF and W from its CSV tables (grid profile
    only), beside this study's, with z = difference / combined error; a clogged case in
    either shows only W."""
    (tmp_path / "exponents.csv").write_text(
        "profile,D,alpha,fit_rho_min,fit_rho_max,exponent_center,exponent_center_err,"
        "exponent_wall,exponent_wall_err,flow_stopped_at\n"
        "grid,8,60,0.06,0.3,1.9,0.03,2.5,0.04,\n"
        "band,8,60,0.06,0.3,9.0,0.03,9.0,0.04,\n"
        "grid,6,45,0.05,0.2,1.6,0.5,2.5,0.6,1.555\n")
    (tmp_path / "imf.csv").write_text(
        "profile,D,alpha,fit_rho_min,fit_rho_max,I_MF,I_MF_err,flow_stopped_at,regime,"
        "ilmf_regime\ngrid,8,60,0.06,0.3,0.55,0.01,,mass flow,funnel flow\n"
        "grid,6,45,0.05,0.2,0.5,0.1,1.555,none (clogged),none (clogged)\n")
    (tmp_path / "flow_rate.csv").write_text(
        "D,alpha,flow_rate,flow_rate_err,flow_stopped_at\n8,60,1.9,0.1,\n6,45,0.0,0.03,1.555\n")
    other = paper_study.read_tables(tmp_path)
    assert other[(8.0, 60.0)]["exponent_wall"] == 2.5            # the grid row, not the band
    lines = paper_study.against_lines([_row(8, 60), _row(6, 45)], other)
    d8 = next(line for line in lines if line.startswith("| 8 | 60 |"))
    # n wall 2.5(4) -> 2.10(5): z = -0.4 / hypot(0.04, 0.05) = -6.2; I_MF 0.55 -> 0.70: +6.7
    assert "(-6.2)" in d8 and "(+6.7)" in d8
    d6 = next(line for line in lines if line.startswith("| 6 | 45 |"))
    assert d6.count("–") == 3 and "0.00(3) → 3.00(10)" in d6    # clogged there: W only
    md = paper_study.markdown("s", [_row(8, 60)], [], against=lines, against_name="the law")
    assert "Against the law" in md
