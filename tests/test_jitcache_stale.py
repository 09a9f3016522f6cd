"""numba checks a cached function against its own source file only: a kernel that calls
(or inlines) a function of another module keeps its old machine code after that module
is edited (measured here: the DEM's campaign fingerprint passed with gravity changed in
dem_reference/pergrain.py). clogmodel.jitcache.invalidate_stale drops the cached code of
a group of modules when any of their sources changed; the DEM's kernels and the reduced
model's call it on import, for every module whose code they compile (JIT_MODULES)."""
import os
import subprocess
import sys
import time

LOOP = """import sys
from numba import njit
from clogmodel.jitcache import invalidate_stale
from . import law
from .law import g


@njit(cache=True)
def f():
    return g() + 1.0


invalidate_stale(sys.modules[__name__], [law.__file__, __file__], "pk")
"""


def _run(tmp_path):
    env = dict(os.environ, PYTHONPATH=str(tmp_path), NUMBA_CACHE_DIR=str(tmp_path / "cache"))
    r = subprocess.run([sys.executable, "-c", "import pk.loop as L; print(L.f())"],
                       env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    return float(r.stdout.split()[-1])


def _law(tmp_path, value):
    p = tmp_path / "pk" / "law.py"
    p.write_text("from numba import njit\n\n\n@njit(cache=True)\ndef g():\n"
                 f"    return {value}\n")
    t = time.time() + (5 if p.exists() else 0)
    os.utime(p, (t, t))        # a new stamp even within the file system's time grain


def test_an_edit_of_a_called_module_recompiles_its_caller(tmp_path):
    (tmp_path / "pk").mkdir()
    (tmp_path / "pk" / "__init__.py").write_text("")
    (tmp_path / "pk" / "loop.py").write_text(LOOP)
    _law(tmp_path, "1.0")
    assert _run(tmp_path) == 2.0
    assert _run(tmp_path) == 2.0                   # from the cache
    stamp = tmp_path / "cache"
    assert list(stamp.rglob("pk.sources.stamp"))
    _law(tmp_path, "5.0")                          # the law changes, its caller does not
    assert _run(tmp_path) == 6.0
    _law(tmp_path, "1.0")                          # and back, as after a test of a break
    assert _run(tmp_path) == 2.0


def test_the_groups_name_every_module_with_jitted_code():
    """A module of compiled code left out of its group would not recompile its callers."""
    import re
    from pathlib import Path

    import clogmodel.kernel
    import dem_reference.kernels
    for mod in (clogmodel.kernel, dem_reference.kernels):
        here = Path(mod.__file__).parent
        jitted = {p.stem for p in here.glob("*.py") if re.search(r"^@njit", p.read_text(), re.M)}
        jitted.discard("jitcache")
        assert jitted <= set(mod.JIT_MODULES), (mod.__name__, jitted - set(mod.JIT_MODULES))
