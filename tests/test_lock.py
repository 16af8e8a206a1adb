"""The lock file of workflow/lock.py: who holds it and whether that process still runs, and
exactly one of several racing processes creates it."""
from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import threading
from pathlib import Path

from workflow.atomic import create_exclusive
from workflow.lock import LockInfo, _pid_start


def _dead_pid() -> int:
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def test_liveness_of_a_lock_holder():
    me = dict(host=socket.gethostname(), pid=os.getpid())
    assert LockInfo(Path("x"), **me, pid_start=_pid_start(os.getpid())).alive() is True
    assert LockInfo(Path("x"), **me, pid_start="1").alive() is False       # the pid was reused
    assert LockInfo(Path("x"), **me, boot_id="another-boot").alive() is False   # rebooted
    assert LockInfo(Path("x"), host=socket.gethostname(), pid=_dead_pid()).alive() is False
    assert LockInfo(Path("x"), host="node17.elsewhere", pid=os.getpid()).alive() is None
    assert LockInfo(Path("x"), error="garbage").alive() is None


def test_exactly_one_of_racing_creators_gets_the_lock_file(tmp_path):
    path = tmp_path / "hopper.lock"
    n = 16
    barrier = threading.Barrier(n)
    won: list[int] = []

    def racer(i):
        barrier.wait()
        try:
            create_exclusive(path, json.dumps({"racer": i}))
            won.append(i)
        except FileExistsError:
            pass

    threads = [threading.Thread(target=racer, args=(i,)) for i in range(n)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(won) == 1
    assert json.loads(path.read_text()) == {"racer": won[0]}          # whole, the winner's
    assert [p.name for p in tmp_path.iterdir()] == ["hopper.lock"]    # no temporary left
