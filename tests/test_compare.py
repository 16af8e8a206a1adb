"""workflow.analysis.compare: the one z-score comparison of the benchmarks, against values
worked out by hand."""
import math

import numpy as np
import pytest

from workflow.analysis.compare import compare_bins, z_scores

NAN, INF = float("nan"), float("inf")
#        z = 2   0    1    -2.4  errors 0   a NaN  errors 0  error inf
A = [10.0, 2.0, 5.0, 0.0, 4.0, NAN, 5.0, 7.0]
EA = [3.0, 1.0, 3.0, 3.0, 0.0, 1.0, 0.0, INF]
B = [0.0, 2.0, 0.0, 12.0, 4.0, 1.0, 6.0, 7.0]
EB = [4.0, 1.0, 4.0, 4.0, 0.0, 1.0, 0.0, 1.0]


def test_z_is_a_minus_b_over_the_combined_error():
    z = z_scores(A, EA, B, EB)
    assert z[:4].tolist() == [2.0, 0.0, 1.0, -2.4]          # (10 - 0) / sqrt(9 + 16) = 2
    assert np.isnan(z[4:]).all()                             # not comparable: not compared


def test_within_k_sigma_counts_the_bins_with_abs_z_at_most_k():
    c = compare_bins(A, EA, B, EB)
    assert c["bins"] == 4
    assert c["within_1sigma"] == 2                           # z = 0 and z = 1 (|z| <= 1)
    assert c["within_2sigma"] == 3                           # and z = 2 itself
    assert c["chi2"] == pytest.approx(4 + 0 + 1 + 5.76)
    assert c["chi2_per_bin"] == pytest.approx(10.76 / 4)
    assert c["max_abs_z"] == pytest.approx(2.4)
    swapped = compare_bins(B, EB, A, EA)                     # b against a: z changes sign
    assert np.array_equal(swapped["z"], -c["z"], equal_nan=True)
    assert swapped["within_2sigma"] == 3


def test_no_comparable_bin():
    c = compare_bins([1.0, NAN], [0.0, 1.0], [2.0, 1.0], [0.0, 1.0])
    assert c["bins"] == 0 and c["within_1sigma"] == c["within_2sigma"] == 0
    assert all(math.isnan(c[k]) for k in ("chi2", "chi2_per_bin", "max_abs_z"))
