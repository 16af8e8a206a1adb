"""The package's face: the user-facing names of ``workflow``, what importing it costs, and a
tree that a non-editable install takes whole."""
import subprocess
import sys
from pathlib import Path

import workflow

ROOT = Path(__file__).resolve().parents[1]


def test_user_facing_names_are_the_modules_own():
    from workflow import (analysis, build_cube, derive, format_plan, load_study,
                          make_figures, run_study, write_tables)
    from workflow.analysis.derived import derive as derive_itself
    from workflow.report.tables import write_tables as tables_itself
    from workflow.data.cube import build_cube as cube_itself
    from workflow.figures.make import make_figures as figures_itself
    from workflow.run.execute import run_study as run_itself
    from workflow.run.plan import format_plan as plan_itself
    from workflow.study.study import load_study as study_itself

    assert (load_study, run_study, build_cube, format_plan, write_tables, make_figures,
            derive) == (study_itself, run_itself, cube_itself, plan_itself, tables_itself,
                        figures_itself, derive_itself)
    assert analysis.derive is derive and analysis.profiles.__module__.endswith(".speeds")
    assert set(workflow.__all__) <= set(dir(workflow))


def test_import_workflow_loads_neither_matplotlib_nor_the_engine_nor_dask():
    code = ("import sys, workflow, xarray as xr; "
            "assert hasattr(xr.Dataset, 'hopper'); "
            "print(sorted(m for m in ('matplotlib', 'sim', 'distributed', 'numba') "
            "if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=ROOT).stdout
    assert out.strip() == "[]"


def test_every_folder_of_modules_is_a_package():
    """pyproject finds the packages sim*, workflow*: a folder of modules without an
    __init__.py would be left out of a wheel or be a namespace package."""
    for top in ("sim", "workflow"):
        for folder in [ROOT / top, *(p for p in (ROOT / top).rglob("*") if p.is_dir())]:
            if any(folder.glob("*.py")):
                assert (folder / "__init__.py").exists(), folder


#: what each subpackage of workflow may import of the others (docs/design.md, "Layout")
# analysis reads the shapes (study.shapes) and the study schema's field names
# (analysis.parameter rejects an unknown key; the schema imported inside the function, so
# that ``import workflow`` loads no engine)
ALLOWED = {"study": set(), "run": {"study"}, "analysis": {"study"},
           "data": {"study", "analysis"},
           "figures": {"analysis"}, "export": {"study", "data", "analysis"},
           "report": {"study", "run", "analysis"}}


def _workflow_imports(path: Path) -> set[str]:
    """The subpackages of workflow (or its top-level modules) that ``path`` imports."""
    import ast

    here = path.relative_to(ROOT).parts[:-1]            # ("workflow", "run"), ...
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = list(here[:len(here) - node.level + 1])
                target = base + (node.module.split(".") if node.module else [])
                names = [target + [a.name] for a in node.names] if not node.module else [target]
            else:
                names = [node.module.split(".")] if node.module else []
        elif isinstance(node, ast.Import):
            names = [a.name.split(".") for a in node.names]
        else:
            continue
        for parts in names:
            if parts[0] == "workflow" and len(parts) > 1:
                found.add(parts[1])
    return found


def test_the_subpackages_import_one_way():
    for sub, allowed in ALLOWED.items():
        for path in sorted((ROOT / "workflow" / sub).glob("*.py")):
            others = _workflow_imports(path) - {sub, "atomic", "__version__"}
            assert others <= allowed, f"{path.relative_to(ROOT)} imports {sorted(others)}"
