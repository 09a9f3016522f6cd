"""The range a fitted set was fitted on ([meta.range], clogmodel.validity): the span of
the records' scenes, written by `clog calibrate`, and a one-line warning from `clog run`
and `clog sweep` on a scene outside it (never for a set placed by hand)."""
import tomllib
from pathlib import Path

import pytest

from clogmodel import Scene
from clogmodel.cli import main
from clogmodel.validity import coordinates, outside_range, scene_span

DATA = Path(__file__).resolve().parents[1] / "clogmodel" / "data"


def _scene(**silo):
    from clogmodel.scenefile import build
    return build({"silo": silo, "mixture": {"x_hf": 0.1}, "fill": {"height": 0.2}})[0]


def test_span_and_outside():
    a, b = _scene(orifice=0.011, width=0.15), _scene(orifice=0.014, width=0.15)
    span = scene_span([a, b])
    assert span["silo.orifice"] == [0.011, 0.014] and span["silo.width"] == [0.15, 0.15]
    assert span["mixture.x_hf"] == [0.1, 0.1]
    # a lower fill is inside (the fitted discharges passed its heights), a taller not
    assert span["fill.height"] == [0.0, pytest.approx(a.initial_fill_height)]
    from clogmodel.scenefile import build
    low = build({"silo": {"orifice": 0.012, "width": 0.15}, "mixture": {"x_hf": 0.1},
                 "fill": {"height": 0.1}})[0]
    tall = build({"silo": {"orifice": 0.012, "width": 0.15}, "mixture": {"x_hf": 0.1},
                  "fill": {"height": 0.4}})[0]
    assert outside_range(low, span) == []
    assert outside_range(tall, span) == ["fill.height = 0.4 m (fitted 0-0.2 m)"]
    assert outside_range(_scene(orifice=0.012, width=0.15), span) == []
    out = outside_range(_scene(orifice=0.016, width=0.20), span)
    assert out == ["silo.orifice = 0.016 m (fitted 0.011-0.014 m)",
                   "silo.width = 0.2 m (fitted 0.15 m)"]
    # the records' own rounding is inside (2 %), a step beyond it is not
    assert outside_range(_scene(orifice=0.0141, width=0.15), span) == []
    assert outside_range(_scene(orifice=0.0145, width=0.15), span)
    assert outside_range(a, None) == [] and outside_range(a, {}) == []


def test_a_pure_fill_is_not_judged_on_the_soft_hard_friction():
    from clogmodel.scenefile import build
    pure = build({"mixture": {"x_hf": 0.0}})[0]
    mix = build({"mixture": {"x_hf": 0.05}, "pairs": {"hyd-hf": {"friction": 0.9}}})[0]
    span = scene_span([pure])
    assert "mu_soft_hard" not in span          # a pure fill spans no friction
    span = {"mu_soft_hard": [0.05, 0.3]}
    assert outside_range(pure, span) == []
    assert outside_range(mix, span) == ["mu_soft_hard = 0.9 (fitted 0.05-0.3)"]
    assert coordinates(mix)["mu_soft_hard"] == 0.9


def _set_with_range(tmp_path, span):
    text = (DATA / "paper-magnitudes.toml").read_text()
    d = tomllib.loads(text)
    lines = [text, "", "[meta.range]"]
    lines += [f'"{k}" = [{lo!r}, {hi!r}]' for k, (lo, hi) in span.items()]
    assert "range" not in d["meta"]
    p = tmp_path / "fitted.toml"
    p.write_text("\n".join(lines) + "\n")
    return p


def test_run_warns_outside_and_not_inside(tmp_path, capsys):
    p = _set_with_range(tmp_path, {"silo.width": [0.15, 0.15]})
    small = ["--set", "fill.grains=300", "--no-plot"]
    assert main(["run", "--params", str(p), "--set", "silo.width=0.2", "--out",
                 str(tmp_path / "a"), *small]) == 0
    err = capsys.readouterr().err
    assert err.count("warning") == 1 and "silo.width = 0.2 m (fitted 0.15 m)" in err
    assert main(["run", "--params", str(p), "--set", "silo.width=0.15", "--out",
                 str(tmp_path / "b"), *small]) == 0
    assert "warning" not in capsys.readouterr().err
    # a set placed by hand has no range: no warning anywhere
    assert main(["run", "--params", "paper-magnitudes", "--set", "silo.width=0.3", "--out",
                 str(tmp_path / "c"), *small]) == 0
    assert "warning" not in capsys.readouterr().err


def test_sweep_warns_once_with_the_count(tmp_path, capsys):
    p = _set_with_range(tmp_path, {"silo.orifice": [0.011, 0.012]})
    sw = tmp_path / "sweep.toml"
    sw.write_text(f'[sweep]\nparams = "{p.name}"\n[base]\nfill = {{ grains = 300 }}\n'
                  '[grid]\n"silo.orifice" = [0.011, 0.012, 0.013, 0.014]\n')
    assert main(["sweep", str(sw), "--out", str(tmp_path / "out"), "--quiet",
                 "--workers", "1"]) == 0
    err = capsys.readouterr().err
    assert err.count("warning") == 1 and "2 of 4 points" in err
    assert "point 2: silo.orifice = 0.013 m (fitted 0.011-0.012 m)" in err


def test_calibrate_writes_the_span_of_its_records(tmp_path):
    from calibration.report import write_toml
    from clogmodel import default_params
    a, b = _scene(orifice=0.011, width=0.15), _scene(orifice=0.013, width=0.15)
    write_toml(tmp_path / "p.toml", {}, default_params(), ["x"], [a, b])
    m = tomllib.loads((tmp_path / "p.toml").read_text())["meta"]
    assert m["range"]["silo.orifice"] == [0.011, 0.013]
    from clogmodel.scenefile import fitted_range
    assert fitted_range(tmp_path / "p.toml")["silo.width"] == [0.15, 0.15]
    assert fitted_range("paper-magnitudes") is None and fitted_range(None) is None


def test_the_dem_set_states_its_range():
    from clogmodel.scenefile import fitted_range
    span = fitted_range("dem-hertz")
    assert span is not None and span["silo.width"] == [0.15, 0.15]
    assert span["silo.orifice"][0] == pytest.approx(0.011)
