"""Two DEM threads beside a busy process must not spin for a core the other needs, and
on a quiet machine must not sleep between the parallel regions of a step: a run on more
than one thread sets GNU OpenMP's wait policy by the machine's load (kernels.wait_policy,
unless the user set it). bench/bench_dem_loaded.py measures the effect."""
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


def test_waiting_threads_spin_on_free_cores_and_sleep_beside_busy_ones():
    from dem_reference.kernels import wait_policy
    assert wait_policy(2, load=0.3, cpus=2) == "ACTIVE"
    assert wait_policy(2, load=1.2, cpus=2) == "PASSIVE"    # one busy process
    assert wait_policy(2, load=3.5, cpus=16) == "ACTIVE"
    assert wait_policy(8, load=9.0, cpus=16) == "PASSIVE"
    assert _policy() in ("ACTIVE", "PASSIVE")               # set, whatever the load now


def test_the_users_choice_is_kept():
    assert _policy(OMP_WAIT_POLICY="ACTIVE") == "ACTIVE"
    assert _policy(NUMBA_THREADING_LAYER="workqueue") == "None"
