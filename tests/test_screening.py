"""benchmarks/screening.py: a task's reading of the tangential law in words, and the paper's
statements judged on the D = 8R and 24R rows of a reading."""
import math

import screening


def test_a_task_reading_is_named_from_the_fields_it_sets():
    assert screening.reading_of({}) == "paper's stated law"
    assert screening.reading_of({"contact.spring": "slip_line", "wall.spring": "slip_line"}) \
        == "spring = slip_line"
    assert screening.reading_of({"wall.spring": "slip_line"}) == "wall spring = slip_line"
    assert screening.reading_of({"contact.spring": "slip_aligned", "wall.spring": "plane"}) \
        == "spring = slip_aligned, wall plane"
    assert screening.reading_of({"contact.regime": "eq6"}) == "regime = eq6"
    assert screening.reading_of({"wall.spring_length": 0.15}) == "spring_length = 0.15 R"
    assert screening.reading_of({"wall.spring_length": math.inf}) == "paper's stated law"


def _row(D, **kw):
    base = dict(reading="r", D=D, alpha=60.0, I_LMF_low=0.8, I_LMF_top=0.95, n_wall=2.0,
                n_center=2.0, I_MF=0.75)
    return {**base, **kw}


def test_the_statements_are_judged_on_both_orifices():
    """A reading with the paper's every statement meets all six; each statement fails alone
    when its one number leaves the paper's range."""
    paper = [_row(8.0), _row(24.0, I_LMF_low=0.66, I_LMF_top=0.64, n_wall=2.18)]
    (v,) = screening.verdicts(paper)
    assert v["met"] == 6
    cases = {1: (0, dict(I_LMF_top=0.85)), 2: (1, dict(I_LMF_top=0.5)),
             3: (1, dict(n_wall=2.3)), 4: (1, dict(n_wall=1.9)), 5: (1, dict(n_center=1.6)),
             6: (0, dict(I_MF=0.56))}
    for n, (which, change) in cases.items():
        rows = [dict(r) for r in paper]
        rows[which].update(change)
        (v,) = screening.verdicts(rows)
        assert not v[f"S{n}"] and v["met"] == 5, (n, v)
    assert screening.verdicts(paper[:1]) == []          # one orifice only: no verdict


def test_a_wall_exponent_larger_only_within_its_errors_is_not_larger():
    """Statement 4 needs the difference to exceed twice its error."""
    a = _row(8.0, n_wall=2.000, n_wall_err=0.010)
    b = _row(24.0, I_LMF_low=0.66, I_LMF_top=0.64, n_wall=2.0001, n_wall_err=0.004)
    (v,) = screening.verdicts([a, b])
    assert not v["S4"]
    b["n_wall"] = 2.05
    (v,) = screening.verdicts([a, b])
    assert v["S4"]


def test_kept_rows_come_back_from_the_csv_and_yield_to_fresh_ones(tmp_path):
    """--keep: a row written to screening.csv reads back with its numbers as floats (so the
    verdicts judge it as before), and a task derived again replaces its kept row."""
    rows = [dict(_row(8.0), study="s", task="a", reading="r", halves_s="1-2 | 2-3"),
            dict(_row(24.0, I_LMF_low=0.66, I_LMF_top=0.64, n_wall=2.18), study="s",
                 task="b", reading="r", halves_s="1-2 | 2-3")]
    out = tmp_path / "out"
    import csv
    out.mkdir()
    with open(out / "screening.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    kept = screening.kept_rows(out / "screening.csv")
    assert kept == rows
    assert screening.verdicts(kept) == screening.verdicts(rows)
    fresh = dict(rows[1], n_wall=2.5)
    merged = screening.merge_rows(kept, [fresh])
    assert [r["task"] for r in merged] == ["a", "b"] and merged[1]["n_wall"] == 2.5


def test_the_three_angles_are_the_same_only_within_their_errors():
    """The paper's three angles at D = 8R: I_LMF ends that differ by less than twice the
    error of the difference are the same; a 45 deg low end 0.18 below the 75 deg one, with
    errors of 0.04, is not; a reading without all three angles gets no verdict."""
    rest = dict.fromkeys(["n_center_err", "n_wall_err", "n_wall_first", "n_wall_second",
                          "I_MF_err", "I_MF_orifice", "I_MF_orifice_err", "W", "W_err"],
                         float("nan"))

    def at(alpha, low, top):
        return _row(8.0, alpha=alpha, I_LMF_low=low, I_LMF_low_err=0.04, I_LMF_top=top,
                    I_LMF_top_err=0.04, **rest)
    same = [at(45.0, 0.80, 0.95), at(60.0, 0.85, 0.97), at(75.0, 0.83, 0.99)]
    apart = [at(45.0, 0.69, 0.95), at(60.0, 0.79, 0.97), at(75.0, 0.87, 0.99)]
    (v,) = screening.angle_verdicts(same)
    assert v["same"]
    (v,) = screening.angle_verdicts(apart)
    assert not v["same"]
    assert screening.angle_verdicts(same[:2]) == []
    assert "| r | 0.80(4) | 0.85(4) | 0.83(4) |" in screening.markdown(same)
