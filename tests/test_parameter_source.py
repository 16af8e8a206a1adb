"""The study schema is the one source of the task parameters: the engine's configuration
(:func:`workflow.run.task.config_from_params`), the analysis's defaults
(:func:`workflow.analysis.parameter`) and docs/dataset.md all come from it."""
from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

import sim
from sim.hopper_config import HopperConfig
from workflow import analysis
from workflow.run.task import config_from_params
from workflow.study import schema
from workflow.study.study import load_study

ROOT = Path(__file__).resolve().parents[1]
#: engine settings no study field reaches: fixed by the paper's protocol or an engine guard
NOT_FROM_THE_STUDY = {"gravity", "initial_speed", "model", "model.max_overlap", "model.wall"}


def _engine_value(cfg: HopperConfig, path: str):
    obj = cfg
    for part in path.split("."):
        obj = getattr(obj, part)
    return obj


def _engine_paths() -> set[str]:
    paths = {f.name for f in dataclasses.fields(HopperConfig)}
    paths |= {"model." + f.name for f in dataclasses.fields(sim.ContactModel)}
    paths |= {"model.wall." + f.name for f in dataclasses.fields(sim.WallContact)}
    return paths


def _tiny_params() -> dict:
    study = load_study(ROOT / "studies" / "tiny.toml")
    return dict(study.tasks()[0].params)


def test_every_engine_setting_comes_from_exactly_one_field():
    targets = [f.engine for f in schema.FIELDS if f.engine is not None]
    assert len(targets) == len(set(targets)), "two fields set the same engine attribute"
    assert set(targets) == _engine_paths() - NOT_FROM_THE_STUDY
    assert all(f.is_task_parameter or f.name == "seed" for f in schema.FIELDS if f.engine)
    assert all(f.engine for f in schema.FIELDS if f.is_task_parameter)


def _changed(f: schema.Field, value):
    """Another valid value of field ``f``."""
    if f.type is str:
        choices = [c.strip('"') for c in f.check.text.removeprefix("one of ").split(", ")]
        return next(c for c in choices if c != value)
    if f.type is int:
        return value + 3
    return value * 1.25 if value not in (0.0, math.inf) else 0.5


#: fields that only exist in a context: the context, set in the base as well
CONTEXT = {"protocol.floor_drop": lambda p: p.update({
    "hopper.shape": "silo", "hopper.silo_diameter": 20.0, "hopper.alpha": 0.0,
    "protocol.floor_drop_time": p["protocol.settle_time"]})}     # a flat silo's floor


@pytest.mark.parametrize("name", [f.name for f in schema.FIELDS if f.engine])
def test_each_field_sets_its_engine_attribute_alone_in_si(name):
    params = _tiny_params()
    CONTEXT.get(name, lambda p: None)(params)
    f = schema.field(name)
    base = config_from_params(params)
    value = schema.task_value(params, name)
    new = _changed(f, value)
    params[name] = new
    if name in ("hopper.shape", "hopper.silo_diameter"):   # a silo and its diameter go together
        params["hopper.shape"], params["hopper.silo_diameter"] = "silo", 20.0
        new = params[name]
    cfg = config_from_params(params)
    radius = float(schema.task_value(params, "grains.radius"))
    expected = new * radius if f.unit == "R" else new
    if f.type is str:
        assert _engine_value(cfg, f.engine) == expected
    else:
        assert _engine_value(cfg, f.engine) == pytest.approx(expected, rel=1e-15)
    moved = {p for p in _engine_paths() - NOT_FROM_THE_STUDY
             if _engine_value(cfg, p) != _engine_value(base, p)}
    also = {"hopper.shape": {"silo_diameter"}, "hopper.silo_diameter": {"shape"}}.get(name, set())
    if f.section == "contact" and "wall." + f.key in schema.WALL_INHERITED \
            and params.get("wall." + f.key) is None:        # the wall inherits it
        also = {"model.wall." + f.key}
    if name == "grains.radius":             # every length in R moves with it
        also = {g.engine for g in schema.FIELDS if g.engine and g.unit == "R"
                and math.isfinite(float(schema.task_value(params, g.name)))
                and float(schema.task_value(params, g.name)) != 0.0}
    assert moved == {f.engine} | also


def test_a_wall_field_left_unset_takes_the_contact_value():
    params = _tiny_params()
    params["contact.mu_s"] = 0.7
    params["wall.mu_s"] = None
    params.pop("wall.spring", None)
    params["contact.spring"] = "slip_line"
    cfg = config_from_params(params)
    assert cfg.model.wall.mu_s == 0.7 and cfg.model.wall.spring == "slip_line"


def test_a_missing_parameter_that_every_task_carries_is_an_error():
    params = _tiny_params()
    del params["contact.kt"]
    with pytest.raises(KeyError, match="contact.kt"):
        config_from_params(params)


def test_analysis_defaults_are_the_schema_defaults():
    ds = xr.Dataset(attrs={"contact.mu_s": 0.45})
    for f in schema.FIELDS:
        if f.name == "contact.mu_s":
            continue
        if not f.is_task_parameter or f.type is str:
            continue
        assert np.isnan(float(analysis.parameter(ds, f.name))) or f.name == "contact.mu_s"
        got = float(analysis.parameter(ds, f.name, analysis.SCHEMA))
        if f.name in schema.WALL_INHERITED:
            expected = float(analysis.parameter(ds, "contact." + f.key, analysis.SCHEMA))
        else:
            expected = float(f.default)
        assert got == expected or (np.isnan(got) and np.isnan(expected)), f.name
    assert float(analysis.parameter(ds, "wall.mu_s", analysis.SCHEMA)) == 0.45
    assert float(analysis.parameter(ds, "grains.polydispersity", analysis.SCHEMA)) == 0.05
    assert float(analysis.parameter(ds, "grains.radius", 0.002)) == 0.002   # explicit wins
    with pytest.raises(TypeError, match="text"):
        analysis.schema_default("hopper.shape")


def test_dataset_doc_holds_exactly_the_task_parameter_table():
    rendering = schema.render_task_parameters()
    doc = (ROOT / "docs" / "dataset.md").read_text()
    assert schema.between_markers(doc, task=True) == rendering, (
        "docs/dataset.md is out of date: run `python -m workflow.study.schema docs/dataset.md`")
    for f in schema.FIELDS:
        if f.engine:
            assert f"`{f.name}`" in rendering and f"`{f.engine}`" in rendering
