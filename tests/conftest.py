import pytest

from clogmodel import Scene, Silo, default_params


@pytest.fixture
def bare_params():
    """Every ingredient off: constant p, no pressure, regular flow, no reservoir,
    no arch composition, no release (every clog permanent, flushed after 2 s)."""
    return default_params().with_changes({
        "pressure": {"model": "none"},
        "flow": {"passing_sigma": 0.0, "crowding": False},
        "blocking": {"pressure_dependence": False, "reference_orifice": 0.011},
        "reservoir": {"enabled": False},
        "arch": {"enabled": False},
        "release": {"enabled": False, "flush_wait": 2.0},
    })


@pytest.fixture
def small_scene():
    return Scene(silo=Silo(orifice=0.011), grains=2000)


@pytest.fixture
def kill_after_checkpoint():
    """Start a `python -m clogmodel.cli ARGS` child, wait until its checkpoint file has
    been written once and a second write has begun, and SIGKILL it there (mid-run, maybe
    mid-write). Skips the test if the child finished before it could be killed."""
    import os
    import signal
    import subprocess
    import sys
    import time

    def run(args, ckpt, what="run"):
        proc = subprocess.Popen([sys.executable, "-m", "clogmodel.cli", *args],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        t0 = time.monotonic()
        while not ckpt.exists() and proc.poll() is None and time.monotonic() - t0 < 120:
            time.sleep(0.005)
        first = ckpt.stat().st_mtime_ns if ckpt.exists() else None
        while ckpt.exists() and ckpt.stat().st_mtime_ns == first and proc.poll() is None:
            time.sleep(0.002)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        if proc.returncode == 0:
            pytest.skip(f"the {what} finished before it could be killed (machine too fast)")
    return run
