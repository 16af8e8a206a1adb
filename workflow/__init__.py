"""hopperflow workflow: study manifests, dask execution, per-task datasets, the cube, analysis, CLI."""

__version__ = "0.1.0"

from . import accessor  # noqa: F401,E402  (registers the Dataset.hopper accessor)
from . import analysis  # noqa: F401,E402
from .cube import build_cube  # noqa: F401,E402
from .execute import run_study  # noqa: F401,E402
from .figures import make_figures  # noqa: F401,E402
from .plan import format_plan  # noqa: F401,E402
from .study import load_study  # noqa: F401,E402
from .tables import write_tables  # noqa: F401,E402

__all__ = ["analysis", "build_cube", "format_plan", "load_study", "make_figures", "run_study",
           "write_tables"]
