"""Values the model cannot honour are refused with the reason (one line, exit 2), and
the warnings name keys a user can set."""
import math

import pytest

from clogmodel import Scene, SceneError, default_params, simulate
from clogmodel.cli import main
from clogmodel.model import TIME_RESOLUTION, Prepared, time_bound

TINY = ["--set", "fill.grains=200", "--no-plot"]


def _one_error(capsys, rc, start):
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "Traceback" not in err, err
    assert err.startswith(start), err
    return err


def test_time_bound_is_the_float64_resolution_of_the_shortest_passing_time():
    assert time_bound(0.01) == pytest.approx(TIME_RESOLUTION * 2 ** 52 * 0.01)
    assert time_bound(0.0) == math.inf and time_bound(math.inf) == math.inf
    prep = Prepared(Scene(grains=200), default_params(), True)
    b = prep.time_bound
    assert 1e5 < b < 1e9
    # at the bound one float64 step of the clock is 1e-6 of the shortest passing time
    assert math.ulp(b) <= TIME_RESOLUTION * prep.tau_min


@pytest.mark.parametrize("key", ["release.flush_wait=1e300", "release.scale=5e8",
                                 "analysis.stop_threshold=1e15"])
def test_times_the_clock_cannot_carry_are_refused(tmp_path, capsys, key):
    err = _one_error(capsys, main(["run", *TINY, "--set", key, "--out", str(tmp_path / "r")]),
                     "clog run: error: " + key.split("=")[0] + " = ")
    assert "the float64 clock is coarser than 1e-06 of the shortest passing time" in err
    assert "give at most " in err
    assert list(tmp_path.iterdir()) == []


def test_inf_and_long_finite_flush_waits_still_run(tmp_path):
    p = default_params().with_changes({"release": {"flush_wait": math.inf}})
    assert simulate(Scene(grains=200), p, seed=1).n_out > 0
    p = default_params().with_changes({"release": {"flush_wait": 1e5}})
    assert simulate(Scene(grains=200), p, seed=1).n_out > 0
    with pytest.raises(SceneError, match="release.flush_wait = 1e\\+300 s"):
        simulate(Scene(grains=200), default_params().with_changes(
            {"release": {"flush_wait": 1e300}}), seed=1)


def test_parameter_set_given_as_the_scene(tmp_path, capsys):
    err = _one_error(capsys, main(["run", "clogmodel/data/dem.toml", *TINY]),
                     "clog run: error: clogmodel/data/dem.toml: looks like a parameter set")
    assert "use --params clogmodel/data/dem.toml (or --params dem" in err
    f = tmp_path / "fitted.toml"
    f.write_text("[meta]\nwritten = 1\n[blocking]\np_hf_ref = 0.02\n")
    err = _one_error(capsys, main(["run", str(f), *TINY]), f"clog run: error: {f}: looks like")
    assert f"use --params {f}" in err and "built-in" not in err
    s = tmp_path / "scene.toml"                # a scene with model sections stays a scene
    s.write_text("[fill]\ngrains = 100\n[release]\nflush_wait = 3.0\n")
    assert main(["run", str(s), "--no-plot", "--out", str(tmp_path / "r")]) == 0


def test_range_warning_names_keys_the_user_sets(tmp_path, capsys):
    assert main(["run", "--params", "dem", "--set", "pairs.hf-hyd.friction=0.9", "--no-plot",
                 "--set", "fill.grains=9000", "--out", str(tmp_path / "r")]) == 0
    warn = [ln for ln in capsys.readouterr().err.splitlines() if "warning" in ln]
    assert len(warn) == 1
    w = warn[0]
    assert "fill.height" not in w and "mu_soft_hard" not in w
    assert "pairs.hf-hyd.friction = 0.9 (fitted 0.05-0.3)" in w
    assert "fill.grains = 9000 (a fill 0.688 m high; fitted fills 0-0.459 m, " \
        "fill.grains <= 6000)" in w
    from clogmodel.params import param_set_meta
    lo, hi = param_set_meta("dem")["range"]["silo.width"]    # the set's own fitted widths
    assert f"silo.width = 0.4 m (fitted {lo:.3g}-{hi:.3g} m)" in w, w
