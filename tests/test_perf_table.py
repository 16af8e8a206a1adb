"""benchmarks/perf_table.py: the table it writes and the blocks it updates (no benches run)."""
import perf_table


def _result():
    scheme = dict(label="x", dt=1e-6, particle_steps_per_s=8e6, simulated_s_per_wall_hour=2.0,
                  paper_study_wall_s=7200.0, paper_study_tasks=15, plan_throughput="",
                  engine_bytes_per_grain=700.0)
    return {"started": "2026-12-16T17:00:00Z", "grains": 20000, "cpu_count": 2,
            "commit": "abc1234", "cpu": "Some CPU",
            "schemes": {"gear4": dict(scheme, label="Gear"),
                        "verlet": dict(scheme, label="Verlet", simulated_s_per_wall_hour=8.0),
                        "implicit": dict(scheme, label="implicit",
                                         simulated_s_per_wall_hour=20.0),
                        "implicit_long": dict(scheme, label="implicit 5e-5",
                                              simulated_s_per_wall_hour=26.0)},
            "threads2": dict(particle_steps_per_s=17e6, serial_particle_steps_per_s=9e6,
                             threads_speedup=1.9, threads_speedup_settled=1.8),
            "in_task": dict(flow_particle_steps_per_s=15e6, ratio_to_bench=0.9,
                            flow_engine_fraction=0.99, flow_steps_per_rebuild=80.0),
            "lammps": None}


def test_table_has_provenance_and_the_ratio_over_verlet():
    text = perf_table.markdown(_result())
    assert "commit abc1234" in text and "Some CPU" in text and "2026-12-16" in text
    assert "| implicit | 8.00 | 20.0 | 2.50x | 2.0 h | 700 B/grain |" in text
    assert "| Verlet | 8.00 | 8.0 | 1.00x |" in text
    assert "| implicit 5e-5 | 8.00 | 26.0 | 3.25x |" in text


def test_the_table_measures_the_preset_and_twice_its_step():
    """Both implicit rows, with distinct keys (one bench record each), the preset's step and
    5e-5 s."""
    rows = {key: (integ, dt) for key, integ, dt, _ in perf_table.SCHEMES}
    assert len(rows) == len(perf_table.SCHEMES)
    assert rows["implicit"] == ("implicit", perf_table._PRESET_DT)
    assert rows["implicit_long"] == ("implicit", 5e-5)


def test_update_replaces_only_the_marked_block(tmp_path):
    page = tmp_path / "README.md"
    page.write_text(f"intro\n{perf_table.BEGIN}\nold\n{perf_table.END}\nafter\n")
    perf_table.update_files([page], "new table")
    assert page.read_text() == f"intro\n{perf_table.BEGIN}\nnew table\n{perf_table.END}\nafter\n"
