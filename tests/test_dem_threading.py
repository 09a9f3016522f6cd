"""numba's threading layer for the DEM: OpenMP first (a TBB parallel region costs
about 0.5 ms to start on the project's 2-core machines), unless the user chose."""
import os
import subprocess
import sys

CODE = ("import numba, dem_reference.kernels; "
        "print(' '.join(numba.config.THREADING_LAYER_PRIORITY))")


def _priority(**env_extra):
    env = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_THREADING_LAYER")}
    env.update(env_extra)
    out = subprocess.run([sys.executable, "-c", CODE], env=env, capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    return out.stdout.split()


def test_openmp_first_by_default():
    assert _priority() == ["omp", "tbb", "workqueue"]


def test_users_choice_is_kept():
    assert _priority(NUMBA_THREADING_LAYER_PRIORITY="workqueue tbb omp") == [
        "workqueue", "tbb", "omp"]
    # a named layer leaves the priority list as numba's own
    assert _priority(NUMBA_THREADING_LAYER="tbb") == ["tbb", "omp", "workqueue"]
