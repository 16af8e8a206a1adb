"""Study files: parsing, every rejection with its message, grid expansion, hashing, docs."""
from __future__ import annotations

import math
import random
import re
import subprocess
import sys
from pathlib import Path

import pytest

from workflow.study import schema
import workflow.study.study as study_module
from workflow.cli import main
from workflow.run.task import config_from_params
from workflow.study.study import (StudyError, derive_seed, load_study, param_hash, parse_study,
                            write_resolved, TASK_PARAMETERS, ADDED_LATER)

ROOT = Path(__file__).resolve().parents[1]


def _load_text(tmp_path: Path, text: str, fname: str = "s.toml"):
    p = tmp_path / fname
    p.write_text(text)
    return p, load_study(p)


def _reject(tmp_path: Path, text: str, fname: str = "s.toml") -> tuple[Path, str]:
    p = tmp_path / fname
    p.write_text(text)
    with pytest.raises(StudyError) as ei:
        load_study(p)
    return p, str(ei.value)


# ------------------------------------------------------------------------------ the studies
def test_paper_study_is_exactly_the_paper():
    s = load_study(ROOT / "studies" / "paper.toml")
    assert s.name == "paper"
    assert s.grid == {"hopper.D": [6.0, 8.0, 12.0, 16.0, 24.0],
                      "hopper.alpha": [45.0, 60.0, 75.0]}
    tasks = s.tasks()
    assert len(tasks) == 15
    p = tasks[0].params
    assert p["grains.count"] == 20000 and p["protocol.dt"] == 1e-6
    assert p["protocol.integrator"] == "gear4" and p["protocol.duration"] == 10.0
    assert p["protocol.settle_time"] == 0.5 and p["grains.radius"] == 0.005
    assert p["contact.mu_s"] == 0.8 and p["contact.mu_d"] == 0.6 and p["contact.E"] == 1e8
    assert s.dims == ["D", "alpha"]


def test_demo_and_tiny_studies_load():
    demo = load_study(ROOT / "studies" / "demo.toml")
    assert len(demo.tasks()) == 15 and demo.dims == ["alpha", "D"]
    counts = {t.params["hopper.D"]: t.params["grains.count"] for t in demo.tasks()}
    assert max(counts.values()) < 20000 and counts[24] > counts[6], counts
    tiny = load_study(ROOT / "studies" / "tiny.toml")
    assert len(tiny.tasks()) == 4


def test_defaults_fill_everything(tmp_path):
    _, s = _load_text(tmp_path, "", fname="my-study.toml")
    assert s.name == "my-study" and s.seed == 1 and s.replicas == 1 and s.dims == []
    (t,) = s.tasks()
    for f in schema.FIELDS:
        if f.is_task_parameter and not f.added_later:
            # an unset wall law parameter is the [contact] value
            expected = (f.default if f.name not in schema.WALL_INHERITED
                        else schema.field("contact." + f.key).default)
            assert t.params[f.name] == expected
    assert set(t.params) == set(TASK_PARAMETERS) - set(ADDED_LATER) | {"seed"}
    assert t.name.startswith("task-")
    assert s.execution == {"workers": 2, "threads_per_task": 1, "scheduler": "",
                           "checkpoint_interval": 600.0, "retries": 1, "max_tasks": 100000,
                           "fill_idle_cores": True}


def test_schema_fields_are_exactly_the_dataset_table():
    text = (ROOT / "docs" / "dataset.md").read_text()
    table = text.split("## Task parameters", 1)[1].split("\n## ", 1)[0]
    keys = set(re.findall(r"^\| `([a-z_.A-Z]+)` \|", table, flags=re.M))
    task_fields = {f.name for f in schema.FIELDS if f.is_task_parameter}
    assert keys == task_fields | {"seed"}
    exe = [f.key for f in schema.FIELDS if f.section == "execution"]
    assert exe == ["workers", "threads_per_task", "scheduler", "checkpoint_interval", "retries",
                   "fill_idle_cores", "max_tasks"]
    assert [f.name for f in schema.FIELDS if not f.section] == list(schema.TOP_LEVEL)
    for f in schema.FIELDS:
        assert f.unit and f.doc and f.check.text


# ------------------------------------------------------------------------------ rejections
REJECTIONS = [
    # (study text, field, part of the message)
    ("sed = 3", "sed", "unknown field (expected one of: name, description, seed, replicas"),
    ("sed = 3", "sed", "did you mean 'seed'?"),
    ("[grains]\ncout = 100", "grains.cout", "did you mean 'count'?"),
    ("[grain]\ncount = 100", "grain", "did you mean 'grains'?"),
    ("mu_s = 0.5", "mu_s", "did you mean [contact] mu_s?"),
    ('[grains]\ncount = "many"', "grains.count", "expected an integer (≥ 10), got string 'many'"),
    ("[execution]\nfill_idle_cores = 1", "execution.fill_idle_cores",
     "expected true or false, got int 1"),
    ("[grains]\ncount = 1500.0", "grains.count", "expected an integer (≥ 10), got float 1500.0"),
    ("[grains]\ncount = 5", "grains.count", "expected ≥ 10, got 5"),
    ("[contact]\nE = true", "contact.E", "expected a number (> 0), got boolean true"),
    ("[contact]\nE = inf", "contact.E", "expected a finite number"),
    ("grains = 5", "grains", "expected a table [grains], got int 5"),
    ("[hopper]\nalpha = 90", "hopper.alpha", "expected 0 ≤ α < 90 degree, got 90.0"),
    ("[hopper]\nalpha = 0", "hopper.alpha",
     "expected 0 < alpha < 90 degrees for the cone (alpha = 0 is a silo's flat bottom), got 0.0"),
    ("[hopper]\nshape = \"silo\"", "hopper.silo_diameter",
     "expected a silo wider than its orifice by two grain diameters"),
    ("[hopper]\nsilo_diameter = 40", "hopper.silo_diameter",
     "a silo diameter is given only with shape = \"silo\""),
    ("[hopper]\nshape = \"silo\"\nsilo_diameter = 10\nD = 8", "hopper.silo_diameter",
     "silo_diameter ≥ 12.2 R (D = 8.0 R), got 10.0"),
    ("[hopper]\nshape = \"bin\"", "hopper.shape", "expected one of"),
    ("[hopper]\nshape = \"silo\"\nsilo_diameter = 12.2\nD = 6\n[grains]\ncount = 1000000",
     "grains.count", "silo diameters tall (> 50)"),
    ("[grid]\n\"hopper.shape\" = [\"cone\", \"silo\"]", "grid.hopper.shape",
     "cannot be swept: one study has one shape"),
    ("[grid]\nalpha = [45, 95]", "grid.alpha[1]", "expected 0 ≤ α < 90 degree, got 95.0"),
    ("[hopper]\nD = 2", "hopper.D", "expected an orifice wider than the largest grain, "
                                    "D > 2·(1+p) = 2.1 R, got 2.0"),
    ("[grid]\nD = [2, 8]", "grid.D", "at D = 2.0: expected an orifice wider than the largest"),
    ("[grains]\npolydispersity = 0.2\n[grid]\nD = [2.3, 8]", "grid.D", "D > 2·(1+p) = 2.4 R"),
    ("[grains]\nradius = 0", "grains.radius", "expected > 0 m, got 0.0"),
    ("[grains]\nradius = -0.005", "grains.radius", "expected > 0 m, got -0.005"),
    ("[contact]\nmu_s = 0.5\nmu_d = 0.6", "contact.mu_d", "expected mu_d ≤ mu_s = 0.5, got 0.6"),
    ('[grid]\n"contact.mu_s" = [0.4, 0.8]', "grid.contact.mu_s",
     "at contact.mu_s = 0.4: expected mu_d ≤ mu_s = 0.4, got 0.6"),
    ("[protocol]\ndt = 0", "protocol.dt", "expected > 0 s, got 0.0"),
    ("[protocol]\ndt = -1e-6", "protocol.dt", "expected > 0 s, got -1e-06"),
    ('[protocol]\nintegrator = "euler"', "protocol.integrator",
     'expected one of "gear4", "verlet", "implicit", got \'euler\''),
    ("[protocol]\nlattice_spacing = 2.0", "protocol.lattice_spacing",
     "expected lattice_spacing ≥ 2·(1+p)·1.05 = 2.205 R"),
    ("[protocol]\nduration = 1.0\naverage_start = 1.0", "protocol.average_start",
     "expected average_start < duration = 1.0 s, got 1.0"),
    ("[protocol]\nduration = 0.5\nsample_interval = 0.6\naverage_start = 0.1",
     "protocol.sample_interval", "expected sample_interval ≤ duration = 0.5 s, got 0.6"),
    ("[grid]\nD = []", "grid.D", "expected a non-empty array of values, got []"),
    ("[grid]\nD = [8, 12, 8]", "grid.D", "expected distinct values, got duplicates: 8.0"),
    ("[grid]\nD = [8, 8.0]", "grid.D", "expected distinct values, got duplicates: 8.0"),
    ("[grid]\nD = 8", "grid.D", "expected an array of values, e.g. D = [8.0], got int 8"),
    ('[grid]\n"wall.E" = 5', "grid.wall.E", "expected an array of values, e.g. wall.E = "
     "[100000000.0], got int 5"),
    ('[grid]\n"contact.mu" = [0.4]', "grid.contact.mu", "did you mean 'contact.mu_s'?"),
    ('[grid]\n"execution.workers" = [1, 2]', "grid.execution.workers",
     "cannot be swept (only task parameters can)"),
    ("[hopper]\nD = 8\n[grid]\nD = [6, 8]", "grid.D",
     "hopper.D is set both in [hopper] and in [grid]"),
    ('[grid]\nD = [6]\n"hopper.D" = [8]', "grid.hopper.D", "swept twice"),
    ('name = "../evil"', "name", "expected a safe folder name"),
    ('name = "two words"', "name", "expected a safe folder name"),
    ("replicas = 0", "replicas", "expected ≥ 1, got 0"),
    ("seed = -1", "seed", "expected ≥ 0, got -1"),
    ('[execution]\nscheduler = "not an address"', "execution.scheduler",
     "expected empty (start a local cluster), a scheduler address"),
    ("[execution]\nretries = -1", "execution.retries", "expected ≥ 0, got -1"),
    # a typo must not hang the tool: the size is counted before anything is expanded
    ("replicas = 1000000000\n[grid]\nD = [6, 8]", "replicas",
     "the study expands to 2 grid points × 1000000000 replicas = 2000000000 tasks, more than "
     "[execution] max_tasks = 100000; expected at most 100000 tasks"),
    ("[execution]\nmax_tasks = 3\n[grid]\nD = [6, 8]\nalpha = [45, 60]", "grid",
     "4 grid points × 1 replica = 4 tasks, more than [execution] max_tasks = 3"),
    ("[execution]\nmax_tasks = 0", "execution.max_tasks", "expected ≥ 1, got 0"),
    ("[protocol]\nchunks = 0", "protocol.chunks", "expected from 1 to 256, got 0"),
    ("[execution]\nthreads_per_task = 4", "execution.threads_per_task",
     "expected at most protocol.chunks = 2 (a chunk of the engine runs on one thread at a "
     "time), got 4"),
    ("[execution]\nthreads_per_task = 4\n[grid]\n\"protocol.chunks\" = [4, 3]",
     "execution.threads_per_task", "expected at most protocol.chunks = 3"),
]


@pytest.fixture
def points_expanded(monkeypatch):
    """The number of grid points the study code has expanded so far (work counted, not
    timed): a list whose length grows by one per point that ``grid_points`` yields."""
    seen = []
    real = study_module.grid_points

    def counting(*args, **kwargs):
        for point in real(*args, **kwargs):
            seen.append(1)
            yield point

    monkeypatch.setattr(study_module, "grid_points", counting)
    return seen


@pytest.mark.parametrize("text,field,message", REJECTIONS)
def test_rejections_name_file_field_and_expectation(tmp_path, text, field, message,
                                                    points_expanded):
    p, err = _reject(tmp_path, text)
    assert len(points_expanded) <= 4          # a refused study is never expanded in full
    line = next((ln for ln in err.splitlines() if ln.startswith(f"{p}: {field}: ")), None)
    assert line is not None, err
    assert message in line, err


def test_every_problem_is_reported_at_once(tmp_path):
    _, err = _reject(tmp_path, "[grains]\ncount = 1\nradius = 0\n[contact]\nE = -1")
    assert len(err.splitlines()) == 3


def test_missing_and_unparsable_files(tmp_path):
    with pytest.raises(StudyError, match=r"nope\.toml: no such file"):
        load_study(tmp_path / "nope.toml")
    p, err = _reject(tmp_path, "name = \n[grid")
    assert err.startswith(f"{p}: not valid TOML:") and "line 1" in err
    with pytest.raises(StudyError, match="is a directory"):
        load_study(tmp_path)
    _, err = _reject(tmp_path, "", fname="bad name.toml")
    assert "name: not given, and the file name 'bad name'" in err


def test_cli_reports_user_errors_without_traceback(tmp_path, capsys):
    p = tmp_path / "bad.toml"
    p.write_text("[grains]\ncount = 'x'\n")
    assert main(["plan", str(p)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"hopper: error: {p}: grains.count: expected an integer")
    assert "Traceback" not in err
    assert main(["run", str(tmp_path / "missing.toml")]) == 2
    assert "missing.toml: no such file" in capsys.readouterr().err


def test_cli_process_exit_status(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text("[hopper]\nalpha = 95\n")
    proc = subprocess.run([sys.executable, "-m", "workflow.cli", "plan", str(p)], cwd=ROOT,
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    assert f"hopper: error: {p}: hopper.alpha: expected 0 ≤ α < 90 degree" in proc.stderr
    assert "Traceback" not in proc.stderr


# ------------------------------------------------------------------------------ grid
def test_grid_is_a_cartesian_product_in_order(tmp_path):
    _, s = _load_text(tmp_path, "[grid]\nD = [6, 8, 12]\nalpha = [45, 60]\n")
    ts = s.tasks()
    assert [(t.coords["D"], t.coords["alpha"]) for t in ts] == \
        [(d, a) for d in (6.0, 8.0, 12.0) for a in (45.0, 60.0)]
    assert all(t.params["hopper.D"] == t.coords["D"] for t in ts)
    assert ts[0].name.startswith("D6_alpha45-") and ts[-1].name.startswith("D12_alpha60-")
    assert len({t.name for t in ts}) == 6 and len({t.params["seed"] for t in ts}) == 6


def test_grid_dotted_keys_quoted_or_nested(tmp_path):
    _, a = _load_text(tmp_path, '[grid]\nD = [8]\n"contact.mu_s" = [0.7, 0.9]\n')
    _, b = _load_text(tmp_path, "[grid]\nD = [8]\ncontact.mu_s = [0.7, 0.9]\n", "b.toml")
    assert a.dims == b.dims == ["D", "contact.mu_s"]
    assert [t.params["contact.mu_s"] for t in a.tasks()] == [0.7, 0.9]
    assert a.tasks()[1].name.startswith("D8_mu_s0.9-")
    assert [t.params for t in a.tasks()] == [t.params for t in b.tasks()]
    _, c = _load_text(tmp_path, '[grid]\n"protocol.integrator" = ["gear4", "verlet"]\n', "c.toml")
    assert [t.params["protocol.integrator"] for t in c.tasks()] == ["gear4", "verlet"]


def test_replicas_add_a_dimension_with_independent_seeds(tmp_path):
    _, s = _load_text(tmp_path, "replicas = 3\n[grid]\nD = [6, 8]\n")
    assert s.dims == ["D", "replica"] and s.coords["replica"] == [0, 1, 2]
    ts = s.tasks()
    assert len(ts) == 6
    assert [t.coords["replica"] for t in ts] == [0, 1, 2, 0, 1, 2]
    assert ts[1].name.startswith("D6_rep1-")
    assert len({t.params["seed"] for t in ts}) == 6
    # apart from the seed, replicas share their parameters
    strip = [{k: v for k, v in t.params.items() if k != "seed"} for t in ts[:3]]
    assert strip[0] == strip[1] == strip[2]


def test_more_tasks_than_max_tasks_is_refused_before_any_is_made(tmp_path, capsys,
                                                                 points_expanded):
    p = tmp_path / "typo.toml"
    p.write_text("replicas = 1000000000\n[grid]\nD = [6, 8]\n")
    for verb in ("plan", "run"):
        assert main([verb, str(p), "--output", str(tmp_path / "out")]) == 2
        assert points_expanded == []          # counted, not expanded
        err = capsys.readouterr().err
        assert err.startswith(f"hopper: error: {p}: replicas: the study expands to 2 grid "
                              "points × 1000000000 replicas = 2000000000 tasks"), err
    assert not (tmp_path / "out").exists()
    _, s = _load_text(tmp_path, "replicas = 2\n[grid]\nD = [6, 8]\n[execution]\n"
                                "max_tasks = 4\n", "fits.toml")
    assert s.n_tasks == len(s.tasks()) == 4 and s.execution["max_tasks"] == 4


# ------------------------------------------------------------------------------ hashing, seeds
def test_task_names_and_seeds_are_stable(tmp_path):
    _, s = _load_text(tmp_path, "seed = 1\n[grid]\nD = [8]\nalpha = [60]\n")
    (t,) = s.tasks()
    # frozen values: a change here silently invalidates every finished study
    assert t.params["seed"] == derive_seed(1, t.params)
    assert t.name == f"D8_alpha60-{param_hash(t.params)[:8]}"
    # (changed once, on purpose, when the [wall] fields, protocol.reinsertion and
    # bins.phi_cells became task parameters)
    assert t.name == "D8_alpha60-bf665c2d", t.name
    assert t.params["seed"] == 412141862, t.params["seed"]


def test_a_field_added_later_keeps_old_tasks_and_enters_when_set(tmp_path):
    """protocol.dashpot_tolerance came after studies had run: at its default the task is the
    one of before (the frozen name above, the demo's names from before the field existed);
    set, it is a task parameter like any other and reaches the engine's configuration."""
    _, s = _load_text(tmp_path, "seed = 1\n[grid]\nD = [8]\nalpha = [60]\n"
                                "[protocol]\ndashpot_tolerance = 1e-7\n")
    (t,) = s.tasks()
    assert "protocol.dashpot_tolerance" not in t.params
    assert t.name == "D8_alpha60-bf665c2d", t.name
    demo = load_study(ROOT / "studies" / "demo.toml").tasks()
    d6 = [x.name for x in demo if x.params["hopper.D"] == 6]
    assert d6 == ["alpha45_D6_count5000-d123727c", "alpha60_D6_count5000-d2de29ae",
                  "alpha75_D6_count5000-6cb9d28b"], d6
    assert config_from_params(t.params).dashpot_tolerance == 1e-7
    assert "dashpot_tolerance" not in config_from_params(t.params).to_dict()

    _, s = _load_text(tmp_path, "seed = 1\n[grid]\nD = [8]\nalpha = [60]\n"
                                "[protocol]\ndashpot_tolerance = 1e-5\n", "b.toml")
    (u,) = s.tasks()
    assert u.params["protocol.dashpot_tolerance"] == 1e-5
    assert u.name != t.name and u.params["seed"] != t.params["seed"]
    cfg = config_from_params(u.params)
    assert cfg.dashpot_tolerance == 1e-5 and cfg.to_dict()["dashpot_tolerance"] == 1e-5
    _, msg = _reject(tmp_path, "[protocol]\ndashpot_tolerance = 0.01\n")
    assert "protocol.dashpot_tolerance" in msg and "from 1e-12 to 0.001" in msg, msg


def test_hash_ignores_spelling_and_execution_but_not_physics(tmp_path):
    base = "[grid]\nD = [8]\nalpha = [60]\n[grains]\ncount = 500\n"
    name = lambda text, f: _load_text(tmp_path, text, f)[1].tasks()[0].hash  # noqa: E731
    ref = name(base, "a.toml")
    assert name("[grains]\ncount = 500\n[grid]\nalpha = [60.0]\nD = [8.0]\n", "b.toml") == ref
    assert name(base + "[execution]\nworkers = 7\nretries = 3\n", "c.toml") == ref
    assert name(base + "[contact]\nmu_s = 0.8\n", "d.toml") == ref        # the default value
    assert name(base.replace("500", "501"), "e.toml") != ref
    assert name(base + "[contact]\nmu_s = 0.9\n", "f.toml") != ref
    assert name("seed = 2\n" + base, "g.toml") != ref                     # another master seed


def test_resolved_manifest_round_trips(tmp_path):
    _, s = _load_text(tmp_path, 'description = "x \\"q\\""\nreplicas = 2\n[grid]\nD = [6, 8]\n'
                                '"contact.mu_s" = [0.7, 0.9]\n[protocol]\ndt = 2e-6\n'
                                '[execution]\nworkers = 3\n')
    out = write_resolved(s, tmp_path / "out" / "study.toml")
    text = out.read_text()
    assert "[bins]" in text and "blocks = 10" in text and "# D: swept in [grid]" in text
    again = load_study(out)
    assert again.name == s.name and again.description == s.description
    assert [t.params for t in again.tasks()] == [t.params for t in s.tasks()]
    assert [t.name for t in again.tasks()] == [t.name for t in s.tasks()]
    assert again.execution == s.execution
    assert not list(out.parent.glob("*.tmp"))


def test_parse_study_accepts_a_dict():
    s = parse_study({"name": "x", "grid": {"alpha": [45, 60]}})
    assert [t.coords for t in s.tasks()] == [{"alpha": 45.0}, {"alpha": 60.0}]


# ------------------------------------------------------------------------------ fuzz
FUZZ_VALUES = ("0", "-1", "1e308", "-1e308", "1000000000", "nan", "inf", "-inf", "true", '"x"',
               "[]", "[1, 1]", "{}", "[" + ", ".join(str(v) for v in range(2000)) + "]")
FUZZ_LINES = ("replicas = 1000000000", "[grid]", '"contact.mu_s" = [0.1, 0.9]',
              "[execution]\nmax_tasks = 1", "[grid]\nD = [" + ", ".join(
                  str(6 + 0.01 * k) for k in range(5000)) + "]")


def _fuzzed_studies(n: int = 150, seed: int = 5):
    """``n`` mutations of the shipped study files: a value replaced by a bad or a huge one, a
    line dropped, a line or a section added (a billion replicas, a 5000-value grid array)."""
    rng = random.Random(seed)
    bases = [(ROOT / "studies" / f"{name}.toml").read_text()
             for name in ("tiny", "demo", "paper", "design_chart")]
    for i in range(n):
        lines = rng.choice(bases).split("\n")
        for _ in range(rng.randint(1, 3)):
            k = rng.randrange(len(lines))
            how = rng.random()
            if how < 0.6 and "=" in lines[k] and not lines[k].lstrip().startswith("#"):
                lines[k] = lines[k].split("=", 1)[0] + "= " + rng.choice(FUZZ_VALUES)
            elif how < 0.8:
                lines.insert(rng.choice([0, k, len(lines)]), rng.choice(FUZZ_LINES))
            else:
                del lines[k]
        yield i, "\n".join(lines)


def test_fuzzed_study_files_are_answered_without_expanding_a_huge_grid(tmp_path,
                                                                        points_expanded):
    """Whatever the file, load_study answers (a Study, or a StudyError) after expanding at
    most [execution] max_tasks grid points (work counted, not timed: a typo such as a
    billion replicas is refused from the counts), and an accepted study expands to at most
    max_tasks tasks."""
    outcomes = set()
    for i, text in _fuzzed_studies():
        p = tmp_path / f"fuzz{i}.toml"
        p.write_text(text)
        points_expanded.clear()
        try:
            s = load_study(p)
        except StudyError:
            outcomes.add("refused")
            # the grid was checked point by point only if its size was within bounds
            assert len(points_expanded) <= schema.field("execution.max_tasks").default, text
        else:
            outcomes.add("accepted")
            assert s.n_tasks <= s.execution["max_tasks"], text
            grid_size = s.n_tasks // s.replicas
            assert len(points_expanded) == grid_size, text      # each point checked once
            if s.n_tasks <= 100:
                assert len(s.tasks()) == s.n_tasks
    assert outcomes == {"refused", "accepted"}


# ------------------------------------------------------------------------------ docs
def test_docs_contain_exactly_the_schema_rendering():
    rendering = schema.render_markdown()
    for f in schema.FIELDS:
        assert f.key in rendering and f.unit in rendering
    checked = 0
    for doc in (ROOT / "docs" / "study-fields.md", ROOT / "README.md"):
        if doc == ROOT / "README.md" and (not doc.exists()
                                          or schema.BEGIN_MARKER not in doc.read_text()):
            continue
        assert schema.between_markers(doc.read_text()) == rendering, (
            f"{doc} is out of date: run `python -m workflow.study.schema {doc}`")
        checked += 1
    assert checked >= 1


# ------------------------------------------------------------------------------ [wall]
def test_wall_values_default_to_contact_and_show_in_the_manifest(tmp_path):
    _, s = _load_text(tmp_path, "[contact]\nmu_d = 0.5\n[wall]\nmu_s = 0.3\nmu_d = 0.2\n")
    (t,) = s.tasks()
    assert t.params["wall.mu_s"] == 0.3 and t.params["wall.mu_d"] == 0.2
    assert t.params["wall.E"] == t.params["contact.E"] == 1e8
    assert t.params["wall.spring_memory"] == math.inf
    text = write_resolved(s, tmp_path / "o" / "study.toml").read_text()
    wall = text.split("[wall]", 1)[1].split("\n[", 1)[0]
    assert "mu_d = 0.2" in wall and "kt = 100.0" in wall and "spring_memory = inf" in wall
    again = load_study(tmp_path / "o" / "study.toml")
    assert [u.params for u in again.tasks()] == [t.params]


def test_wall_follows_a_swept_contact_value_and_can_be_swept(tmp_path):
    _, s = _load_text(tmp_path, '[grid]\n"contact.mu_d" = [0.2, 0.4]\n')
    assert [t.params["wall.mu_d"] for t in s.tasks()] == [0.2, 0.4]
    _, s = _load_text(tmp_path, '[grid]\nalpha = [60]\n"wall.mu_d" = [0.1, 0.3]\n'
                                '"wall.spring_memory" = [inf, 0.01]\n', "b.toml")
    assert s.dims == ["alpha", "wall.mu_d", "wall.spring_memory"]
    ps = [t.params for t in s.tasks()]
    assert [(p["wall.mu_d"], p["wall.spring_memory"]) for p in ps] == [
        (0.1, math.inf), (0.1, 0.01), (0.3, math.inf), (0.3, 0.01)]
    assert all(p["contact.mu_d"] == 0.6 for p in ps)          # the grains keep theirs
    assert len({t.name for t in s.tasks()}) == 4


@pytest.mark.parametrize("text,where,part", [
    ("[wall]\nmu_d = 0.9\n", "wall.mu_d", "mu_d ≤ its mu_s = 0.8"),
    ("[wall]\nmu_s = 0.1\n", "wall.mu_s", "got mu_d = 0.6"),      # the inherited mu_d
    ("[wall]\nspring_memory = 0.0\n", "wall.spring_memory", "> 0"),
    ("[wall]\nspring_memory = -inf\n", "wall.spring_memory", "finite"),
    ("[wall]\nE = -1.0\n", "wall.E", "> 0"),
    ("[wall]\nmu = 0.3\n", "wall.mu", "did you mean 'mu_s'?"),
    ('[protocol]\nreinsertion = "top"\n', "protocol.reinsertion", '"uniform", "lowest"'),
    ('[contact]\nspring = "parallel"\n', "contact.spring", '"plane", "slip_line", "slip_aligned"'),
    ('[wall]\nspring = "slip"\n', "wall.spring", '"plane", "slip_line", "slip_aligned"'),
    ('[contact]\nregime = "luding"\n', "contact.regime", '"hysteretic", "eq6"'),
    ("[wall]\nspring_length = 0.0\n", "wall.spring_length", "> 0"),
    ("[wall]\nspring_length = -0.1\n", "wall.spring_length", "> 0"),
])
def test_bad_wall_and_protocol_values_are_rejected(tmp_path, text, where, part):
    _, msg = _reject(tmp_path, text)
    assert where in msg and part in msg, msg


def test_the_tangential_readings_are_task_parameters_that_reach_the_engine(tmp_path):
    """[contact] spring/regime, [wall] spring/spring_length: at their defaults a task is the one
    of before (the frozen name); set, they enter the task (name, hash, seed) and its SI
    configuration (the slip length in m), and an unset [wall] spring follows [contact]."""
    base = "seed = 1\n[grid]\nD = [8]\nalpha = [60]\n"
    _, s = _load_text(tmp_path, base + '[contact]\nspring = "plane"\nregime = "hysteretic"\n'
                                       '[wall]\nspring = "plane"\nspring_length = inf\n')
    (t,) = s.tasks()
    assert t.name == "D8_alpha60-bf665c2d", t.name
    assert not {"contact.spring", "contact.regime", "wall.spring",
                "wall.spring_length"} & set(t.params)
    cfg = config_from_params(t.params)
    assert (cfg.model.spring, cfg.model.wall_spring, cfg.model.regime) == \
        ("plane", "plane", "hysteretic")
    assert math.isinf(cfg.model.wall.spring_length)

    _, s = _load_text(tmp_path, base + '[contact]\nspring = "slip_line"\nregime = "eq6"\n'
                                       '[wall]\nspring_length = 0.2\n', "b.toml")
    (u,) = s.tasks()
    assert (u.params["contact.spring"], u.params["wall.spring"], u.params["contact.regime"],
            u.params["wall.spring_length"]) == ("slip_line", "slip_line", "eq6", 0.2)
    cfg = config_from_params(u.params)
    assert cfg.model.wall_spring == "slip_line" and cfg.model.regime == "eq6"
    assert cfg.model.wall.spring_length == pytest.approx(0.2 * u.params["grains.radius"])
    assert u.name != t.name

    # the wall alone: plane between grains, slip_aligned at the wall
    _, s = _load_text(tmp_path, base + '[wall]\nspring = "slip_aligned"\n', "c.toml")
    (w,) = s.tasks()
    assert "contact.spring" not in w.params and w.params["wall.spring"] == "slip_aligned"
    cfg = config_from_params(w.params)
    assert (cfg.model.spring, cfg.model.wall_spring) == ("plane", "slip_aligned")
    # the wall set back to plane under slip_line grains is kept: it is not the inherited value
    _, s = _load_text(tmp_path, base + '[contact]\nspring = "slip_line"\n'
                                       '[wall]\nspring = "plane"\n', "d.toml")
    (x,) = s.tasks()
    assert config_from_params(x.params).model.wall_spring == "plane"
