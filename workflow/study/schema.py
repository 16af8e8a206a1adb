"""The study-file schema: every field with its type, default, unit, check and meaning.

One table drives everything: validation of study files (:mod:`workflow.study.study`), the resolved
manifest written next to the outputs, and the field reference in the documentation
(:func:`render_markdown`, kept in docs/study-fields.md between ``<!-- schema:begin -->`` and
``<!-- schema:end -->``).

Field names are dotted: ``"grains.count"`` lives in the ``[grains]`` table of the study file;
top-level fields (``name``, ``description``, ``seed``, ``replicas``) have no dot.  The
task-parameter fields (sections grains, hopper, contact, protocol, bins) are exactly the table
of ``docs/dataset.md``; ``[execution]`` fields steer how tasks run and never enter a task's
parameters or its hash.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Any, Callable

from sim import DASHPOT_TOLERANCE_RANGE as TOL_V_RANGE, DEFAULT_DASHPOT_TOLERANCE as TOL_V
from sim.kernels.contact import REGIMES, SPRING_RULES
from sim.hopper import MIN_LATTICE_SPACING
from sim.simulation import DEFAULT_CHUNKS, MAX_CHUNKS
from sim.hopper_config import min_silo_diameter

__all__ = [
    "Check", "Field", "FIELDS", "FIELD_BY_NAME", "SECTIONS", "TASK_SECTIONS", "TOP_LEVEL",
    "GRID_SHORTHANDS", "CROSS_CHECKS", "WALL_INHERITED", "field", "check_value", "cross_check",
    "wall_value", "task_value",
    "render_markdown", "render_task_parameters", "BEGIN_MARKER", "END_MARKER",
    "TASK_BEGIN_MARKER", "TASK_END_MARKER", "replace_between_markers", "between_markers",
]

BEGIN_MARKER = "<!-- schema:begin -->"
END_MARKER = "<!-- schema:end -->"
#: the markers of the task-parameter table (docs/dataset.md, :func:`render_task_parameters`)
TASK_BEGIN_MARKER = "<!-- task-parameters:begin -->"
TASK_END_MARKER = "<!-- task-parameters:end -->"


# --------------------------------------------------------------------------------- checks
@dataclass(frozen=True)
class Check:
    """A value check: ``test(value) -> bool`` and the human text of what is expected."""

    text: str
    test: Callable[[Any], bool]

    def __call__(self, value: Any) -> bool:
        return bool(self.test(value))


def _num(text: str, test: Callable[[float], bool]) -> Check:
    return Check(text, test)


POSITIVE = _num("> 0", lambda v: v > 0)
NON_NEGATIVE = _num("≥ 0", lambda v: v >= 0)
ANY_TEXT = Check("any text", lambda v: True)

_SAFE_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]{0,99}$")
SAFE_NAME = Check(
    "a safe folder name: letters, digits, '.', '_', '-', starting with a letter or digit, "
    "at most 100 characters",
    lambda v: bool(_SAFE_NAME.match(v)),
)


def _scheduler_ok(v: str) -> bool:
    if v == "":
        return True
    if any(c.isspace() for c in v):
        return False
    return ":" in v or v.endswith(".json")


SCHEDULER = Check(
    'empty (start a local cluster), a scheduler address such as "tcp://10.0.0.5:8786", '
    "or the path of a scheduler file (*.json)",
    _scheduler_ok,
)


def one_of(*choices: str) -> Check:
    return Check("one of " + ", ".join(f'"{c}"' for c in choices), lambda v: v in choices)


# --------------------------------------------------------------------------------- fields
@dataclass(frozen=True)
class Field:
    """One study-file field.

    name     dotted key (``section.key``) or a top-level key
    type     ``int``, ``float`` or ``str`` (ints are accepted for floats; bools never)
    default  the value used when the field is absent (``None``: derived, see doc)
    unit     the unit of the value *in the study file* (UDUNITS-like, or R for mean radii)
    check    the value check (cross-field rules live in :data:`CROSS_CHECKS`)
    doc      one-line meaning
    added_later  a task parameter added after studies had been run: left out of a task's
             parameters (its name, hash and seed) while it holds its default, so that those
             tasks keep their identity and their results are found again
    engine   where a task parameter goes in the engine's configuration
             (:class:`sim.hopper_config.HopperConfig`): an attribute name, ``model.<name>`` of
             its :class:`sim.ContactModel` or ``model.wall.<name>`` of the wall's
             :class:`sim.WallContact`; a value in ``R`` becomes metres on the way
             (:func:`workflow.run.task.config_from_params`). None: no engine setting.
    """

    name: str
    type: type
    default: Any
    unit: str
    check: Check
    doc: str
    default_text: str | None = None   # how the default reads in the docs, when not the value
    allow_inf: bool = False           # a float field that accepts inf (TOML ``inf``)
    added_later: bool = False
    engine: str | None = None

    @property
    def section(self) -> str:
        return self.name.split(".", 1)[0] if "." in self.name else ""

    @property
    def key(self) -> str:
        return self.name.split(".", 1)[1] if "." in self.name else self.name

    @property
    def is_task_parameter(self) -> bool:
        return self.section in TASK_SECTIONS

    @property
    def type_name(self) -> str:
        return {int: "integer", float: "number", str: "string", bool: "boolean"}[self.type]


TASK_SECTIONS = ("grains", "hopper", "contact", "wall", "protocol", "bins")
SECTIONS = TASK_SECTIONS + ("execution",)
TOP_LEVEL = ("name", "description", "seed", "replicas")

# [grid] shorthands: the short key in the study file -> the dotted field, and the cube dim name
GRID_SHORTHANDS = {"D": "hopper.D", "alpha": "hopper.alpha"}

F = Field
FIELDS: tuple[Field, ...] = (
    # top level
    F("name", str, None, "—", SAFE_NAME,
      "study name; outputs go to <output>/<name>/", default_text="the file name without .toml"),
    F("description", str, "", "—", ANY_TEXT, "free text, copied into the cube's attributes"),
    F("seed", int, 1, "1", NON_NEGATIVE,
      "master seed; every task derives its own seed from it and the task's parameters",
      engine="seed"),
    F("replicas", int, 1, "1", _num("≥ 1", lambda v: v >= 1),
      "independent seeds per grid point; > 1 adds a cube dimension `replica`"),
    # grains
    F("grains.count", int, 20000, "1", _num("≥ 10", lambda v: v >= 10),
      "number of grains in the hopper", engine="n_grains"),
    F("grains.radius", float, 0.005, "m", POSITIVE, "mean grain radius R", engine="radius"),
    F("grains.polydispersity", float, 0.05, "1", _num("0 ≤ p < 0.5", lambda v: 0 <= v < 0.5),
      "p: radii uniform in R·[1−p, 1+p]", engine="polydispersity"),
    F("grains.density", float, 8000.0, "kg m-3", POSITIVE, "grain material density",
      engine="density"),
    # hopper
    F("hopper.D", float, 8.0, "R", POSITIVE,
      "orifice diameter in mean radii; must exceed 2·(1+p) (wider than the largest grain); "
      "`D` in [grid]", engine="orifice_diameter"),
    F("hopper.alpha", float, 60.0, "degree", _num("0 ≤ α < 90", lambda v: 0 <= v < 90),
      "wall angle from the horizontal (a silo's bottom; 0: the flat bottom, silo only); "
      "`alpha` in [grid]", engine="alpha_deg"),
    F("hopper.shape", str, "cone", "—", one_of("cone", "silo"),
      "the vessel: \"cone\" (the paper's conical hopper) or \"silo\" (a vertical cylinder "
      "of diameter silo_diameter over a bottom of angle alpha ending at the orifice); "
      "not sweepable", added_later=True, engine="shape"),
    F("hopper.silo_diameter", float, 0.0, "R", NON_NEGATIVE,
      "diameter of the silo's cylinder in mean radii (shape = \"silo\" only; 0 for the "
      "cone); at least D + 4·(1+p)", added_later=True, engine="silo_diameter"),
    # contact
    F("contact.E", float, 1e8, "Pa", POSITIVE, "Young's modulus of grains and walls",
      engine="model.E"),
    F("contact.A", float, 0.01, "s", NON_NEGATIVE, "dissipative constant of the normal force",
      engine="model.A"),
    F("contact.kt", float, 100.0, "N m-1", NON_NEGATIVE, "tangential spring stiffness k_t",
      engine="model.kt"),
    F("contact.gamma_t", float, 0.1, "kg s-1", NON_NEGATIVE, "tangential damping γ_t",
      engine="model.gamma_t"),
    F("contact.mu_s", float, 0.8, "1", NON_NEGATIVE, "static friction coefficient μ_s",
      engine="model.mu_s"),
    F("contact.mu_d", float, 0.6, "1", NON_NEGATIVE,
      "dynamic friction coefficient μ_d; must not exceed μ_s", engine="model.mu_d"),
    F("contact.spring", str, "plane", "—", one_of(*SPRING_RULES),
      "the tangential spring's rule (docs/physics.md, \"Readings of the tangential law\"): "
      "\"plane\" (the spring turned into the tangent plane for the contact's whole life), "
      "\"slip_line\" (it keeps only its component along the slip) or \"slip_aligned\" (it "
      "keeps its length along the slip); grains and walls", added_later=True,
      engine="model.spring"),
    F("contact.regime", str, "hysteretic", "—", one_of(*REGIMES),
      "static/dynamic logic: \"hysteretic\" (a sliding contact slides on while |f0| > μ_d f_n) "
      "or \"eq6\" (the paper's eq. 6 as printed: static whenever |f0| ≤ μ_s f_n); grains and "
      "walls", added_later=True, engine="model.regime"),
    # wall (grain–wall contacts; each law parameter defaults to the [contact] value)
    F("wall.E", float, None, "Pa", POSITIVE, "Young's modulus of the walls",
      default_text="the `[contact]` value", engine="model.wall.E"),
    F("wall.A", float, None, "s", NON_NEGATIVE, "dissipative constant of grain–wall contacts",
      default_text="the `[contact]` value", engine="model.wall.A"),
    F("wall.kt", float, None, "N m-1", NON_NEGATIVE, "tangential stiffness of grain–wall contacts",
      default_text="the `[contact]` value", engine="model.wall.kt"),
    F("wall.gamma_t", float, None, "kg s-1", NON_NEGATIVE,
      "tangential damping of grain–wall contacts", default_text="the `[contact]` value",
      engine="model.wall.gamma_t"),
    F("wall.mu_s", float, None, "1", NON_NEGATIVE, "static grain–wall friction coefficient",
      default_text="the `[contact]` value", engine="model.wall.mu_s"),
    F("wall.mu_d", float, None, "1", NON_NEGATIVE,
      "dynamic grain–wall friction coefficient; must not exceed the wall's μ_s",
      default_text="the `[contact]` value", engine="model.wall.mu_d"),
    F("wall.spring_memory", float, math.inf, "s", _num("> 0 (inf: no leak)", lambda v: v > 0),
      "memory time T of the wall's tangential spring, dζ/dt = v_t − ζ/T (a diagnostic option; "
      "`inf` is the paper's law: the spring lasts as long as the contact)",
      default_text="`inf`", allow_inf=True, engine="model.wall.spring_memory"),
    F("wall.spring", str, None, "—", one_of(*SPRING_RULES),
      "the spring rule of grain–wall contacts (as `[contact] spring`)",
      default_text="the `[contact]` value", added_later=True, engine="model.wall.spring"),
    F("wall.spring_length", float, math.inf, "R",
      _num("> 0 (inf: never forgotten)", lambda v: v > 0),
      "slip length ℓ after which a grain–wall spring is reset to zero (the path ∫|v_t| dt of "
      "its contact point along the wall; a faceted wall's facet size; an option, `inf` is the "
      "paper's law)", default_text="`inf`", allow_inf=True, added_later=True,
      engine="model.wall.spring_length"),
    # protocol
    F("protocol.dt", float, 1e-6, "s", POSITIVE, "integration time step", engine="dt"),
    F("protocol.integrator", str, "gear4", "—", one_of("gear4", "verlet", "implicit"),
      "time integrator (gear4: the paper's fourth-order Gear predictor–corrector; verlet: "
      "velocity Verlet; implicit: leapfrog with every contact's normal dashpot solved "
      "implicitly, the same physics as gear4 up to dt = 5e-5 s in the convergence test, see the "
      "README)", engine="integrator"),
    F("protocol.dashpot_tolerance", float, TOL_V, "m s-1",
      _num("from {:g} to {:g}".format(*TOL_V_RANGE),
           lambda v: TOL_V_RANGE[0] <= v <= TOL_V_RANGE[1]),
      "implicit integrator only: the dashpot solve (projected Gauss–Seidel) stops when a sweep "
      "moves no velocity by more than this; the error of a velocity is then about a tenth of "
      "it (a numerical option, see the README)", added_later=True, engine="dashpot_tolerance"),
    F("protocol.chunks", int, DEFAULT_CHUNKS, "1",
      _num(f"from 1 to {MAX_CHUNKS}", lambda v: 1 <= v <= MAX_CHUNKS),
      "row chunks of the engine's kernels: they fix the order of every sum, so a task gives "
      "the same numbers, bit for bit, on any number of threads up to `chunks` (one, two, or "
      "moved onto an idle core half-way); at least `execution.threads_per_task` (a numerical "
      "option: other values change a run by round-off)", added_later=True, engine="chunks"),
    F("protocol.lattice_spacing", float, 3.5, "R", POSITIVE,
      "spacing of the initial cubic lattice; at least 2·(1+p)·1.05", engine="lattice_spacing"),
    F("protocol.settle_time", float, 0.5, "s", NON_NEGATIVE,
      "settling time with the orifice closed", engine="settle_time"),
    F("protocol.floor_drop", float, 0.0, "R", NON_NEGATIVE,
      "flat-bottomed silo only: how far the floor (bottom and closed lid), with the bed on "
      "it, goes down relative to the cylinder, at constant speed, over the last "
      "`floor_drop_time` of the settling; the bed rubs along the cylinder and mobilises its "
      "wall friction, as Janssen's theory assumes (0: at rest, the default). Run in the "
      "floor's frame: the cylinder slides up along itself; the settled bed is recorded at "
      "the opening, while it slides",
      added_later=True, engine="floor_drop"),
    F("protocol.floor_drop_time", float, 0.2, "s", POSITIVE,
      "the time over which the floor is lowered; at most `settle_time`", added_later=True,
      engine="floor_drop_time"),
    F("protocol.duration", float, 10.0, "s", POSITIVE, "flow time after the orifice opens",
      engine="duration"),
    F("protocol.reinsert_interval", float, 0.1, "s", POSITIVE,
      "period of reinserting discharged grains on top of the material", engine="reinsert_interval"),
    F("protocol.reinsertion", str, "uniform", "—", one_of("uniform", "lowest", "off"),
      "where reinserted grains go: uniform (the paper's: random positions uniformly over the "
      "top surface), lowest (the lowest of 8 random positions: fills hollows first) or off "
      "(none: the bed drains, for the flow rate against the fill height; discharged grains "
      "are parked at rest beside the vessel)",
      engine="reinsertion"),
    F("protocol.sample_interval", float, 0.005, "s", POSITIVE,
      "period of the snapshots that feed the averages; at most `duration`",
      engine="sample_interval"),
    F("protocol.average_start", float, 1.0, "s", NON_NEGATIVE,
      "start of the averaging window, after opening; less than `duration`", engine="average_start"),
    # bins
    F("bins.cell_size", float, 2.0, "R", POSITIVE, "cell size of the meridional (r, z) field grid",
      engine="cell_size"),
    F("bins.radial_bin", float, 2.0, "R", POSITIVE, "bin width along ρ (distance from the vertex)",
      engine="radial_bin"),
    F("bins.band_width", float, 2.0, "R", POSITIVE,
      "width of the centre and wall bands of the profiles", engine="band_width"),
    F("bins.phi_cells", int, 10, "1", _num("≥ 2", lambda v: v >= 2),
      "polar-angle columns of the paper's (ρ, φ) grid from the axis to the wall (column 0: the "
      "axis profile, the last: the wall profile)", engine="phi_cells"),
    F("bins.blocks", int, 10, "1", _num("≥ 2", lambda v: v >= 2),
      "time blocks of the averaging window (batch-means errors)", engine="n_blocks"),
    # execution (not task parameters; never hashed)
    F("execution.workers", int, 2, "1", _num("≥ 1", lambda v: v >= 1),
      "worker processes of the local cluster (1 thread each); `--workers` overrides"),
    F("execution.threads_per_task", int, 1, "1", _num("≥ 1", lambda v: v >= 1),
      "threads the engine may use inside one task; at most `protocol.chunks` (the numbers "
      "do not depend on it)"),
    F("execution.scheduler", str, "", "—", SCHEDULER,
      "address of an existing dask scheduler (or scheduler file); `--scheduler` overrides"),
    F("execution.checkpoint_interval", float, 600.0, "s", POSITIVE,
      "wall time between checkpoints of a running task"),
    F("execution.retries", int, 1, "1", NON_NEGATIVE,
      "extra attempts for a failed task before it is recorded as failed"),
    F("execution.fill_idle_cores", bool, True, "—", Check("true or false", lambda v: True),
      "when fewer tasks are left than the local cluster has workers, the running tasks take "
      "the idle cores as engine threads (from their next progress report; a local cluster "
      "only: on a scheduler the idle workers may sit on other machines)"),
    F("execution.max_tasks", int, 100000, "1", _num("≥ 1", lambda v: v >= 1),
      "the most tasks the study may expand to (grid points × replicas): a study of more is "
      "an error, found before any task is made (a typo such as `replicas = 1000000000` must "
      "not hang `hopper plan`); raise it for a study that means it"),
)
del F

FIELD_BY_NAME: dict[str, Field] = {f.name: f for f in FIELDS}


def field(name: str) -> Field:
    return FIELD_BY_NAME[name]


# --------------------------------------------------------------------------------- checks
def _describe(value: Any) -> str:
    if isinstance(value, bool):
        return f"boolean {str(value).lower()}"
    if isinstance(value, str):
        return f"string {value!r}"
    if isinstance(value, (int, float)):
        return f"{type(value).__name__} {value!r}"
    if isinstance(value, list):
        return "an array"
    if isinstance(value, dict):
        return "a table"
    return f"{type(value).__name__} {value!r}"


def check_value(f: Field, value: Any) -> tuple[Any, str | None]:
    """Type-check, normalise and check one value of field ``f``.

    Returns ``(normalised value, None)`` or ``(None, "expected ..., got ...")``.
    """
    if f.type is int:
        if isinstance(value, bool) or not isinstance(value, int):
            return None, f"expected an integer ({f.check.text}), got {_describe(value)}"
    elif f.type is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return None, f"expected a number ({f.check.text}), got {_describe(value)}"
        value = float(value)
        if not (math.isfinite(value) or (f.allow_inf and value == math.inf)):
            return None, f"expected a finite number ({f.check.text}), got {value!r}"
    elif f.type is str:
        if not isinstance(value, str):
            return None, f"expected a string ({f.check.text}), got {_describe(value)}"
    elif f.type is bool:
        if not isinstance(value, bool):
            return None, f"expected true or false, got {_describe(value)}"
    if not f.check(value):
        unit = "" if f.unit in ("1", "—") else f" {f.unit}"
        return None, f"expected {f.check.text}{unit}, got {value!r}"
    return value, None


#: [wall] fields whose value, when not given, is the [contact] field of the same key
WALL_INHERITED = ("wall.E", "wall.A", "wall.kt", "wall.gamma_t", "wall.mu_s", "wall.mu_d",
                  "wall.spring")


def task_value(params: dict, name: str) -> Any:
    """The value of field ``name`` for a task whose flat parameters are ``params``: its own;
    else, for a field the task leaves out while it holds its default (``added_later``), the
    field's default; an inherited ``[wall]`` field unset or absent takes the ``[contact]``
    value (:data:`WALL_INHERITED`).

    Raises KeyError when a field that every task carries is missing from ``params``."""
    f = FIELD_BY_NAME[name]
    if name in params:
        value = params[name]
    elif f.added_later:
        value = f.default
    else:
        raise KeyError(f"task parameter {name!r} is missing from the task's parameters")
    if value is None and name in WALL_INHERITED:
        return task_value(params, "contact." + f.key)
    return value


def wall_value(p: dict, name: str) -> Any:
    """The value used for wall field ``name`` in the flat parameters ``p``: its own, or the
    ``[contact]`` value when it is unset (None)."""
    v = p.get(name)
    return p["contact." + name.split(".", 1)[1]] if v is None else v


# Cross-field rules on a resolved flat parameter dict: (fields involved, the rule's function).
# Each function returns None or (field to blame, "expected ..." message).
def _rule_mu(p: dict) -> tuple[str, str] | None:
    if p["contact.mu_d"] > p["contact.mu_s"]:
        return ("contact.mu_d",
                f"expected mu_d ≤ mu_s = {p['contact.mu_s']!r}, got {p['contact.mu_d']!r}")
    return None


def _rule_wall_mu(p: dict) -> tuple[str, str] | None:
    mus, mud = wall_value(p, "wall.mu_s"), wall_value(p, "wall.mu_d")
    if mud > mus:
        blamed = "wall.mu_d" if p.get("wall.mu_d") is not None else "wall.mu_s"
        return (blamed, f"expected the wall's mu_d ≤ its mu_s = {mus!r}, got mu_d = {mud!r} "
                        "(an unset wall value is the [contact] one)")
    return None


def _rule_orifice(p: dict) -> tuple[str, str] | None:
    lim = 2.0 * (1.0 + p["grains.polydispersity"])
    if not p["hopper.D"] > lim:
        return ("hopper.D",
                f"expected an orifice wider than the largest grain, D > 2·(1+p) = {lim:.6g} R, "
                f"got {p['hopper.D']!r}")
    return None


def _rule_shape(p: dict) -> tuple[str, str] | None:
    shape, d = p.get("hopper.shape", "cone"), p["hopper.D"]
    ds = p.get("hopper.silo_diameter", 0.0)
    if shape == "cone":
        if ds != 0:
            return ("hopper.silo_diameter", f"a silo diameter is given only with shape = "
                                            f"\"silo\"; expected 0 for the cone, got {ds!r}")
        if not p["hopper.alpha"] > 0:
            return ("hopper.alpha", f"expected 0 < alpha < 90 degrees for the cone (alpha = 0 "
                                    f"is a silo's flat bottom), got {p['hopper.alpha']!r}")
        return None
    grain = 2.0 * (1.0 + p["grains.polydispersity"])       # the largest grain diameter, R
    lim = min_silo_diameter(d, grain)                       # the engine's rule
    if not ds >= lim:
        return ("hopper.silo_diameter",
                f"expected a silo wider than its orifice by two grain diameters and at least "
                f"four grains wide, silo_diameter ≥ {lim:.6g} R (D = {d!r} R), got {ds!r}"
                + (" (set it for shape = \"silo\")" if ds == 0 else ""))
    # the initial lattice fills a column of N a^3 / (pi (R_s - 1.1 R_max)^2): a study that
    # asks for one taller than MAX_FILL_ASPECT silo diameters is a typo, not a silo
    inner = 0.5 * ds - 1.1 * (1.0 + p["grains.polydispersity"])
    column = p["grains.count"] * p["protocol.lattice_spacing"] ** 3 / (math.pi * inner ** 2)
    if column > MAX_FILL_ASPECT * ds:
        return ("grains.count",
                f"{p['grains.count']} grains on a lattice of {p['protocol.lattice_spacing']!r} R "
                f"fill a column {column / ds:.0f} silo diameters tall (> {MAX_FILL_ASPECT}); "
                f"expected a wider silo, fewer grains or a closer lattice")
    return None


#: the tallest initial fill of a silo, in silo diameters, a study may ask for
MAX_FILL_ASPECT = 50
#: task parameters that cannot be swept in [grid]: the cube's profile coordinate depends on
#: the shape (rho for the cone, the height for a silo), so one study has one shape
NOT_SWEEPABLE = {"hopper.shape": "one study has one shape (the cube's profiles are along rho "
                                 "for the cone, along the height for a silo); run one study "
                                 "per shape"}


def _rule_lattice(p: dict) -> tuple[str, str] | None:
    lim = MIN_LATTICE_SPACING * (1.0 + p["grains.polydispersity"])    # the engine's rule
    if not p["protocol.lattice_spacing"] >= lim:
        return ("protocol.lattice_spacing",
                f"expected lattice_spacing ≥ 2·(1+p)·1.05 = {lim:.6g} R (grains must not "
                f"overlap at the start), got {p['protocol.lattice_spacing']!r}")
    return None


def _rule_floor_drop(p: dict) -> tuple[str, str] | None:
    drop = p.get("protocol.floor_drop", 0.0)
    if drop == 0:
        return None
    if p.get("hopper.shape", "cone") != "silo" or p["hopper.alpha"] != 0:
        return ("protocol.floor_drop",
                f"a floor drop needs a flat-bottomed silo (shape = \"silo\", alpha = 0: its "
                f"floor moves along its own normal, which the contact law allows), got "
                f"shape = {p.get('hopper.shape', 'cone')!r}, alpha = {p['hopper.alpha']!r}")
    t = p.get("protocol.floor_drop_time", 0.2)
    if not t <= p["protocol.settle_time"]:
        return ("protocol.floor_drop_time",
                f"expected floor_drop_time ≤ settle_time = {p['protocol.settle_time']!r} s "
                f"(the floor is lowered at the end of the settling), got {t!r}")
    return None


def _rule_average(p: dict) -> tuple[str, str] | None:
    if not p["protocol.average_start"] < p["protocol.duration"]:
        return ("protocol.average_start",
                f"expected average_start < duration = {p['protocol.duration']!r} s, "
                f"got {p['protocol.average_start']!r}")
    return None


def _rule_sample(p: dict) -> tuple[str, str] | None:
    if not p["protocol.sample_interval"] <= p["protocol.duration"]:
        return ("protocol.sample_interval",
                f"expected sample_interval ≤ duration = {p['protocol.duration']!r} s, "
                f"got {p['protocol.sample_interval']!r}")
    return None


CROSS_CHECKS: tuple[tuple[tuple[str, ...], Callable[[dict], tuple[str, str] | None]], ...] = (
    (("contact.mu_s", "contact.mu_d"), _rule_mu),
    (("wall.mu_s", "wall.mu_d", "contact.mu_s", "contact.mu_d"), _rule_wall_mu),
    (("hopper.D", "grains.polydispersity"), _rule_orifice),
    (("protocol.floor_drop", "protocol.floor_drop_time", "protocol.settle_time",
      "hopper.shape", "hopper.alpha"), _rule_floor_drop),
    (("hopper.shape", "hopper.silo_diameter", "hopper.D", "hopper.alpha",
      "grains.polydispersity", "grains.count", "protocol.lattice_spacing"), _rule_shape),
    (("protocol.lattice_spacing", "grains.polydispersity"), _rule_lattice),
    (("protocol.average_start", "protocol.duration"), _rule_average),
    (("protocol.sample_interval", "protocol.duration"), _rule_sample),
)


def cross_check(params: dict) -> list[tuple[tuple[str, ...], str, str]]:
    """All cross-field violations of a flat parameter dict: ``[(fields, blamed, message)]``."""
    out = []
    for fields, rule in CROSS_CHECKS:
        res = rule(params)
        if res is not None:
            out.append((fields, res[0], res[1]))
    return out


# --------------------------------------------------------------------------------- docs
def _fmt_default(f: Field) -> str:
    if f.default_text is not None:
        return f.default_text
    v = f.default
    if isinstance(v, str):
        return f'`"{v}"`'
    if isinstance(v, bool):
        return f"`{str(v).lower()}`"
    if isinstance(v, float):
        return f"`{v!r}`"
    return f"`{v}`"


def render_markdown() -> str:
    """The study-file field reference as a Markdown table (one row per field, schema order)."""
    lines = [
        "| field | type | default | unit | check | meaning |",
        "|---|---|---|---|---|---|",
    ]
    for f in FIELDS:
        shown = f"`{f.name}`" if not f.section else f"`[{f.section}]` `{f.key}`"
        check = f.check.text.replace("|", "\\|")
        lines.append(f"| {shown} | {f.type_name} | {_fmt_default(f)} | {f.unit} | {check} | "
                     f"{f.doc.replace('|', chr(92) + '|')} |")
    lines.append(
        "| `[grid]` `KEY = [v1, v2, ...]` | array | (none: one task) | unit of KEY | each value "
        "as for KEY; non-empty, no duplicates | Cartesian product; `D`, `alpha` or the dotted "
        "name of any task parameter (e.g. `\"contact.mu_s\"`); each key becomes a cube "
        "dimension |")
    lines.append(
        "| `[grid.zip]` `KEY = [v1, v2, ...]` | array | (none) | unit of KEY | at least 2 keys, "
        "arrays of equal length, each value as for KEY; the first key's values distinct; no "
        "key also in `[grid]` | tied keys: their i-th values go together, as one cube "
        "dimension named after the first key (the others are coordinates along it), combined "
        "with the `[grid]` keys as a product; keys as in `[grid]` |")
    return "\n".join(lines) + "\n"


def render_task_parameters() -> str:
    """The task parameters as a Markdown table (docs/dataset.md): the dotted key, default and
    unit of the task's dict, the check, and the engine setting each one becomes
    (:attr:`Field.engine`; lengths in R become metres)."""
    lines = ["| key | default | unit | check | engine setting (SI) |", "|---|---|---|---|---|"]
    for f in FIELDS:
        if f.engine is None:
            continue
        check = f.check.text.replace("|", "\\|")
        if f.added_later:
            check += " (added later: absent while at its default)"
        default = ("(derived)" if f.name == "seed"
                   else f"`contact.{f.key}`" if f.name in WALL_INHERITED
                   else _fmt_default(f))
        metres = " × R → m" if f.unit == "R" else ""
        lines.append(f"| `{f.name}` | {default} | {f.unit} | {check} | "
                     f"`{f.engine}`{metres} |")
    return "\n".join(lines) + "\n"


def _markers(task: bool) -> tuple[str, str]:
    return (TASK_BEGIN_MARKER, TASK_END_MARKER) if task else (BEGIN_MARKER, END_MARKER)


def replace_between_markers(text: str, rendering: str | None = None, *,
                            task: bool = False) -> str:
    """Return ``text`` with the part between the schema markers (``task``: the
    task-parameter markers) replaced by the rendering."""
    if rendering is None:
        rendering = render_task_parameters() if task else render_markdown()
    begin, end = _markers(task)
    b = text.index(begin) + len(begin)
    e = text.index(end, b)
    return text[:b] + "\n" + rendering + text[e:]


def between_markers(text: str, *, task: bool = False) -> str:
    """The text between the schema markers (``task``: the task-parameter markers), without
    the newline after the begin marker."""
    begin, end = _markers(task)
    b = text.index(begin) + len(begin)
    e = text.index(end, b)
    inner = text[b:e]
    return inner[1:] if inner.startswith("\n") else inner


def _main(argv: list[str] | None = None) -> int:
    import argparse
    import pathlib

    ap = argparse.ArgumentParser(
        prog="python -m workflow.study.schema",
        description="print the study-field table, or rewrite it between the schema markers "
                    "(and the task-parameter table between its markers) of the given Markdown "
                    "files")
    ap.add_argument("files", nargs="*", type=pathlib.Path)
    args = ap.parse_args(argv)
    if not args.files:
        print(render_markdown(), end="")
        return 0
    for p in args.files:
        text = p.read_text(encoding="utf-8")
        for task in (False, True):
            if _markers(task)[0] in text:
                text = replace_between_markers(text, task=task)
        p.write_text(text, encoding="utf-8")
        print(f"updated {p}")
    return 0


if __name__ == "__main__":
    raise SystemExit(_main())
