"""Two DEM threads beside a busy process must not spin for a core the other needs: a
run on more than one thread makes GNU OpenMP's waiting threads sleep
(OMP_WAIT_POLICY=PASSIVE, unless the user set it). bench/bench_dem_loaded.py measures
the effect."""
import os
import subprocess
import sys

CODE = ("import os\nfrom dem_reference.kernels import prefer_openmp\n"
        "prefer_openmp()\nprint(os.environ.get('OMP_WAIT_POLICY'))\n")


def _policy(**env):
    base = {k: v for k, v in os.environ.items()
            if k not in ("OMP_WAIT_POLICY", "NUMBA_THREADING_LAYER",
                         "NUMBA_THREADING_LAYER_PRIORITY")}
    out = subprocess.run([sys.executable, "-c", CODE], capture_output=True, text=True,
                         env=dict(base, **env), timeout=120)
    assert out.returncode == 0, out.stderr
    return out.stdout.strip()


def test_waiting_threads_sleep():
    assert _policy() == "PASSIVE"


def test_the_users_choice_is_kept():
    assert _policy(OMP_WAIT_POLICY="ACTIVE") == "ACTIVE"
    assert _policy(NUMBA_THREADING_LAYER="workqueue") == "None"
