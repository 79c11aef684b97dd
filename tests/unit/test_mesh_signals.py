"""The stop-signal flag every long-running process uses: a burst of signals never deadlocks it.

A handler that took a lock (threading.Event.set) deadlocked a service when a second signal
arrived while the first handler held the lock: the process then outlived its launcher.
"""

from __future__ import annotations

import subprocess
import sys
import textwrap

from harpia.services.mesh.signals import StopOnSignal

BURST = textwrap.dedent(
    """
    import os, signal, threading
    from harpia.services.mesh.signals import StopOnSignal

    flag = StopOnSignal()

    def fire():
        for _ in range(2000):
            os.kill(os.getpid(), signal.SIGTERM)

    t = threading.Thread(target=fire)
    t.start()
    seen = flag.wait(30.0)
    while t.is_alive():  # the handler keeps running for the rest of the burst: it must not block
        flag.wait(0.01)
    t.join()
    flag.restore()
    print("stopped" if seen else "missed")
    """
)


def test_a_burst_of_stop_signals_is_seen_and_never_blocks() -> None:
    r = subprocess.run([sys.executable, "-c", BURST], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "stopped"


def test_wait_times_out_without_a_signal() -> None:
    with StopOnSignal() as flag:
        assert flag.wait(0.1) is False and not flag.is_set()
