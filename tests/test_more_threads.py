"""A task's numbers do not depend on its threads: the engine's row chunks fix every sum's order.

A running task may be moved onto more engine threads (the end of a study, when cores fall
idle: ``HopperRun.set_threads`` and its ``threads_request`` hook). With the default two
chunks the same task on one thread, on two, and moved from one to two half-way gives the same
task file, number for number; only the wall time, the rates and the thread record differ.
"""
import numba
import numpy as np
import pytest

from sim.hopper import HopperRun
from test_hopper import small_config
from workflow.run.task import config_from_params, describe_threads, result_to_dataset
from workflow.study.study import load_study

pytestmark = pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2,
                                reason="needs 2 Numba threads")

#: the task-file attributes that may differ between runs of one task: how long it took, how
#: fast, and on which threads (everything else, every variable included, must be equal)
RUN_ATTRIBUTES = {"wall_time_s", "particle_steps_per_s", "engine_threads",
                  "engine_thread_changes", "history", "settle_particle_steps_per_s",
                  "flow_particle_steps_per_s", "settle_engine_fraction", "flow_engine_fraction"}


def _cfg(**kw):
    return small_config(integrator="implicit", dt=2.5e-5, dashpot_tolerance=1e-6, **kw)


def test_one_step_on_two_threads_is_the_step_on_one():
    cfg = _cfg()
    run = HopperRun(cfg)
    run.sim.run(2000)                                 # a settling bed, full of contacts
    state = run.state_dict()
    one, two = HopperRun(cfg), HopperRun(cfg)
    one.load_state_dict(state)
    two.load_state_dict(state)
    assert two.set_threads(2) and not two.set_threads(2)
    assert (one.sim.threads, two.sim.threads) == (1, 2)
    assert one.sim.chunks == two.sim.chunks == 2
    one.sim.run(50)
    two.sim.run(50)
    assert one.sim.n_contacts[0] > 40
    assert one.sim.state.work.chunk[0, 2] > 0        # pairs did reach into the next chunk
    assert np.array_equal(two.sim.position, one.sim.position)
    assert np.array_equal(two.sim.velocity, one.sim.velocity)
    assert np.array_equal(two.sim.contacts(), one.sim.contacts())


def test_threads_beyond_the_chunks_are_capped():
    cfg = _cfg(chunks=2)
    run = HopperRun(cfg)
    assert run.set_threads(5) and run.sim.threads == 2


def _task():
    """The tiny study's first task on the implicit integrator (its dashpot solve is the
    kernel whose order matters most: Gauss–Seidel visits the contacts chunk by chunk)."""
    t = load_study("studies/tiny.toml").tasks()[0]
    params = {**t.params, "protocol.integrator": "implicit", "protocol.dt": 2.5e-5,
              "protocol.dashpot_tolerance": 1e-6, "protocol.duration": 0.15}
    return t, params


def _task_dataset(threads=1, move_at=None):
    t, params = _task()
    cfg = config_from_params(params)
    run = HopperRun(cfg, threads=threads, progress_interval=0.0)
    if move_at is not None:
        run.threads_request = lambda: 2 if run.sim.time >= move_at else None
    res = run.run()
    return result_to_dataset(res, params, t.coords, t.name), res


@pytest.mark.slow
def test_a_task_gives_the_same_file_on_one_thread_on_two_and_moved_half_way():
    one, r1 = _task_dataset(1)
    two, r2 = _task_dataset(2)
    half = r1.config.settle_time + 0.5 * r1.config.duration
    moved, rm = _task_dataset(1, move_at=half)
    assert r1.thread_log == [[0.0, 1]] and r2.thread_log == [[0.0, 2]]
    (t0, n0), (t1, n1) = rm.thread_log
    assert (t0, n0, n1) == (0.0, 1, 2) and half <= t1 < half + 0.01
    assert describe_threads(rm.thread_log) == f"1 from t = 0 s; 2 from t = {t1:.6g} s"
    assert r1.discharged_mass[-1] > 0                 # it flowed
    for other in (two, moved):
        assert set(other.data_vars) == set(one.data_vars)
        for v in one.variables:
            assert one[v].equals(other[v]), v         # every number, NaNs at the same places
        differ = {k for k in one.attrs if not np.array_equal(one.attrs[k], other.attrs.get(k))}
        assert differ <= RUN_ATTRIBUTES, differ - RUN_ATTRIBUTES


def test_the_thread_log_survives_a_checkpoint_and_records_a_resume_on_other_threads(tmp_path):
    cfg = _cfg()
    ckpt = tmp_path / "run.ckpt"
    run = HopperRun(cfg)
    run.sim.run(10)
    assert run.set_threads(2)
    run.sim.run(10)
    run.save_checkpoint(ckpt)
    t_move = 10 * cfg.dt
    assert run.thread_log == [[0.0, 1], [pytest.approx(t_move), 2]]
    same = HopperRun(cfg, checkpoint_path=ckpt, threads=2)     # resumed on 2: no new entry
    assert same.resumed and same.thread_log == run.thread_log
    back = HopperRun(cfg, checkpoint_path=ckpt, threads=1)     # resumed on 1: logged
    assert back.thread_log[:2] == run.thread_log
    assert back.thread_log[2] == [pytest.approx(20 * cfg.dt), 1]
    # and it continues bit for bit: the chunks came back with the state
    same.sim.run(30)
    back.sim.run(30)
    assert np.array_equal(same.sim.position, back.sim.position)
    assert describe_threads([[0.0, 1]]) == "1"
    assert describe_threads([[0.5, 2]]) == "2 from t = 0.5 s (unknown before)"
    assert describe_threads(None) == "unknown"
