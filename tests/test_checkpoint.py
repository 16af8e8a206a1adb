"""Checkpoints (sim.checkpoint) and the engine's atomic write (sim.atomic): a failed write
keeps the previous checkpoint and leaves no temporary file; a good one round-trips."""
import errno
import os

import numpy as np
import pytest

import sim.atomic
from sim.atomic import atomic_write
from sim.checkpoint import read_state, write_state
from sim.hopper import HopperConfig, HopperRun

R = 0.005


def tiny_run(**kw):
    base = dict(n_grains=100, radius=R, orifice_diameter=8 * R, alpha_deg=60.0,
                lattice_spacing=2.4 * R, settle_time=0.002, duration=0.004,
                reinsert_interval=0.002, sample_interval=0.002, average_start=0.0, n_blocks=2,
                seed=3)
    base.update(kw)
    return HopperRun(HopperConfig(**base))


def _full(*a, **k):
    raise OSError(errno.ENOSPC, "No space left on device")


# ---------------------------------------------------------------- sim.atomic
def test_atomic_write_replaces_the_file_whole(tmp_path):
    path = tmp_path / "f.bin"
    path.write_bytes(b"old")
    with atomic_write(path) as fh:
        fh.write(b"new ")
        assert path.read_bytes() == b"old"          # not visible before the block ends
        fh.write(b"content")
    assert path.read_bytes() == b"new content"
    assert [p.name for p in tmp_path.iterdir()] == ["f.bin"]
    umask = os.umask(0)
    os.umask(umask)
    assert path.stat().st_mode & 0o777 == 0o666 & ~umask   # as open(path, "wb") would


@pytest.mark.parametrize("where", ["write", "fsync", "replace"])
def test_failed_atomic_write_keeps_the_old_file_and_no_temporary(tmp_path, monkeypatch, where):
    path = tmp_path / "f.bin"
    path.write_bytes(b"old")
    if where == "fsync":
        monkeypatch.setattr(sim.atomic.os, "fsync", _full)
    elif where == "replace":
        monkeypatch.setattr(sim.atomic.os, "replace", _full)
    with pytest.raises(OSError, match="No space left"):
        with atomic_write(path) as fh:
            fh.write(b"half a")
            if where == "write":
                _full()
    assert path.read_bytes() == b"old"
    assert [p.name for p in tmp_path.iterdir()] == ["f.bin"]


def test_interrupted_atomic_write_leaves_no_temporary(tmp_path):
    path = tmp_path / "f.bin"
    with pytest.raises(KeyboardInterrupt):
        with atomic_write(path) as fh:
            fh.write(b"x")
            raise KeyboardInterrupt
    assert list(tmp_path.iterdir()) == []


# ---------------------------------------------------------------- sim.checkpoint
def test_failed_checkpoint_write_leaves_no_file(tmp_path, monkeypatch):
    """A full disk while the checkpoint is written: the error propagates, the previous
    checkpoint stays as it was and no temporary file is left behind."""
    run = tiny_run()
    ckpt = tmp_path / "x.ckpt"
    run.save_checkpoint(ckpt)
    before = ckpt.read_bytes()
    monkeypatch.setattr(np, "savez", _full)
    with pytest.raises(OSError):
        run.save_checkpoint(ckpt)
    assert ckpt.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["x.ckpt"]


def test_checkpoint_full_disk_at_fsync_keeps_the_previous_one(tmp_path, monkeypatch):
    run = tiny_run()
    ckpt = tmp_path / "x.ckpt"
    run.save_checkpoint(ckpt)
    before = ckpt.read_bytes()
    run.sim.run(50)
    monkeypatch.setattr(sim.atomic.os, "fsync", _full)
    with pytest.raises(OSError, match="No space left"):
        run.save_checkpoint(ckpt, wall_s=1.0)
    assert ckpt.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["x.ckpt"]
    fresh = tiny_run()
    fresh.load_checkpoint(ckpt)                      # still a valid checkpoint: of step 0
    assert fresh.sim.step == 0


def test_checkpoint_round_trip(tmp_path):
    run = tiny_run()
    run.sim.run(50)
    run.discharged, run.crossed, run.n_reinserted = 0.25, 3, 2
    run.series["time"].append(0.001)
    ckpt = tmp_path / "x.ckpt"
    run.save_checkpoint(ckpt, wall_s=2.5)
    with np.load(ckpt) as z:                          # the file format
        assert {"meta", "above"} <= set(z.files)
        assert any(k.startswith("sim__") for k in z.files)
        assert any(k.startswith("acc__") for k in z.files)
    other = tiny_run()
    other.load_checkpoint(ckpt)
    assert other.sim.step == run.sim.step
    assert np.array_equal(other.sim.position, run.sim.position)
    assert np.array_equal(other.sim.velocity, run.sim.velocity)
    assert (other.discharged, other.crossed, other.n_reinserted) == (0.25, 3, 2)
    assert other.series["time"] == [0.001] and other.wall_time_before == 2.5
    assert other.rng.bit_generator.state == run.rng.bit_generator.state


def test_state_round_trip_keeps_every_array_and_dtype(tmp_path):
    """sim.checkpoint works on the dict alone: names, shapes, dtypes and bits come back."""
    state = {"a": np.arange(6, dtype=np.int32).reshape(2, 3),
             "b": np.array([np.pi, -0.0, np.inf]), "c": np.array("text"), "e": np.zeros(0)}
    path = tmp_path / "s.ckpt"
    write_state(state, path)
    back = read_state(path)
    assert set(back) == set(state)
    for k, v in state.items():
        assert back[k].dtype == v.dtype and back[k].shape == v.shape
        assert back[k].tobytes() == v.tobytes()
    with open(path, "wb") as fh:                          # a file with a pickled object
        np.savez(fh, x=np.array([{"a": 1}], dtype=object))
    with pytest.raises(ValueError, match="pickle"):       # is refused
        read_state(path)
