"""A running task moved onto more engine threads (the end of a study, when cores fall idle):
``HopperRun.set_threads`` and its ``threads_request`` hook.

One step after the move agrees with the same step on one thread to round-off (only the
threaded kernels' summation order differs); a whole task moved half-way agrees with its
one-thread run within the batch-means errors of the flow rate (the dynamics is chaotic, so
the two are independent realisations after the move).
"""
import numba
import numpy as np
import pytest

from sim.hopper import HopperRun
from test_hopper import small_config
from workflow.analysis.flowrate import fit_flow_rate
from workflow.run.task import describe_threads

pytestmark = pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2,
                                reason="needs 2 Numba threads")


def _cfg(**kw):
    return small_config(integrator="implicit", dt=2.5e-5, dashpot_tolerance=1e-6, **kw)


def test_one_step_on_two_threads_agrees_to_round_off():
    cfg = _cfg()
    run = HopperRun(cfg)
    run.sim.run(2000)                                 # a settling bed, full of contacts
    state = run.state_dict()
    one, two = HopperRun(cfg), HopperRun(cfg)
    one.load_state_dict(state)
    two.load_state_dict(state)
    assert two.set_threads(2) and not two.set_threads(2)
    assert (one.sim.threads, two.sim.threads) == (1, 2)
    one.sim.run(1)
    two.sim.run(1)
    assert one.sim.n_contacts[0] > 40
    scale = np.abs(one.sim.velocity).max()
    np.testing.assert_allclose(two.sim.position, one.sim.position, rtol=0, atol=1e-12)
    np.testing.assert_allclose(two.sim.velocity, one.sim.velocity, rtol=0, atol=1e-9 * scale)


@pytest.mark.slow
def test_task_moved_to_two_threads_agrees_within_the_errors():
    cfg = _cfg(n_grains=500, duration=0.2, average_start=0.05)
    plain = HopperRun(cfg).run()
    moved = HopperRun(cfg, progress_interval=0.0)
    half = cfg.settle_time + 0.5 * cfg.duration
    moved.threads_request = lambda: 2 if moved.sim.time >= half else None
    res = moved.run()
    assert moved.sim.threads == 2
    w = [fit_flow_rate(r.time, r.discharged_mass, cfg.average_start) for r in (plain, res)]
    (w1, e1), (w2, e2) = w
    assert w1 > 0 and e1 > 0 and e2 > 0
    assert abs(w1 - w2) < 3.0 * np.hypot(e1, e2), w
    assert not np.array_equal(plain.final_position, res.final_position)   # it did move
    # the move is on record: the result's thread log and the task file's attributes
    assert plain.thread_log == [[0.0, 1]]
    (t0, n0), (t1, n1) = res.thread_log
    assert (t0, n0, n1) == (0.0, 1, 2) and half <= t1 < half + 0.01
    assert describe_threads(res.thread_log) == f"1 from t = 0 s; 2 from t = {t1:.6g} s"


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
    assert describe_threads([[0.0, 1]]) == "1"
    assert describe_threads([[0.5, 2]]) == "2 from t = 0.5 s (unknown before)"
    assert describe_threads(None) == "unknown"
