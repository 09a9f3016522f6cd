"""numba's threading layer for the DEM: a System on more than one thread makes
OpenMP the first choice (a TBB parallel region costs about 0.5 ms to start on the
project's 2-core machines), unless the user chose; one thread leaves numba's
default; and the DEM trade-off pool spawns instead of forking once OpenMP runs."""
import os
import subprocess
import sys

CODE = """
import numba
from dem_reference.system import DEMSettings, System
from test_dem_neighbors import box_scene, loose_grains
pos, vel, codes = loose_grains(20, seed=2)
s = System(box_scene(), pos, codes, vel=vel, top=0.1, settings=DEMSettings(threads={th}))
s.step(5)
from calibration.tradeoff_dem import _pool_context
print(" ".join(numba.config.THREADING_LAYER_PRIORITY), numba.threading_layer(),
      _pool_context().get_start_method())
"""
NUMBA_DEFAULT = ["tbb", "omp", "workqueue"]


def _run(th, **env_extra):
    env = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_THREADING_LAYER")}
    env.update(env_extra)
    env["PYTHONPATH"] = os.pathsep.join([os.path.dirname(__file__), env.get("PYTHONPATH", "")])
    out = subprocess.run([sys.executable, "-c", CODE.format(th=th)], env=env,
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    words = out.stdout.split()
    return words[:3], words[3], words[4]


def test_two_threads_take_openmp_and_the_pool_spawns():
    priority, layer, start = _run(2)
    assert priority == ["omp", "tbb", "workqueue"] and layer == "omp"
    assert start == "spawn"      # a fork would be terminated by numba's OpenMP check


def test_one_thread_leaves_numbas_default():
    priority, layer, start = _run(1)
    assert priority == NUMBA_DEFAULT
    assert start == ("spawn" if layer == "omp" else "fork")


def test_users_choice_is_kept():
    priority, layer, _ = _run(2, NUMBA_THREADING_LAYER="workqueue")
    assert priority == NUMBA_DEFAULT and layer == "workqueue"
    priority, _, _ = _run(2, NUMBA_THREADING_LAYER_PRIORITY="workqueue tbb omp")
    assert priority == ["workqueue", "tbb", "omp"]
