"""Named parameter sets: `--params NAME` takes a built-in set (clogmodel/data/NAME.toml)
as well as a file; the built-in default is the hand-set `paper-magnitudes`; every set
carries its provenance in [meta]; a set fitted by `clog calibrate` works as a named
set (written into a temporary sets directory here: no fitted set is shipped until the
DEM campaign exists)."""
import shutil
import tomllib
from pathlib import Path

import pytest

import clogmodel.params as P
from clogmodel import Scene, default_params, load_scene_file, simulate
from clogmodel.cli import build_parser, main
from clogmodel.scene import SceneError

DATA = Path(P.__file__).parent / "data"


def test_default_is_the_hand_set_paper_magnitudes():
    assert P.DEFAULT_SET == "paper-magnitudes" and "paper-magnitudes" in P.param_set_names()
    assert load_scene_file(None, (), "paper-magnitudes")[1] == default_params()
    m = P.param_set_meta("paper-magnitudes")
    assert m["provenance"] == "hand-set" and "by hand" in m["description"]


def test_every_shipped_set_carries_its_provenance():
    for name in P.param_set_names():
        m = tomllib.loads((DATA / f"{name}.toml").read_text())["meta"]
        assert m["name"] == name
        for key in ("description", "provenance", "commit", "date", "records"):
            assert key in m, (name, key)
        if m["provenance"] == "fitted":        # a fitted set states its records and intervals
            assert m["records"] and any(isinstance(v, dict) and "blocking" == k
                                        for k, v in m.items())


def test_unknown_name_is_one_line_with_the_sets(capsys):
    with pytest.raises(SceneError, match="did you mean 'paper-magnitudes'"):
        load_scene_file(None, (), "paper-magnitude")
    assert main(["run", "--params", "paper-magnitude", "--no-plot"]) == 2
    err = capsys.readouterr().err
    from clogmodel.params import param_set_names
    assert err.count("\n") == 1 and f"built-in sets: {', '.join(param_set_names())}" in err
    assert "paper-magnitudes" in param_set_names() and "dem" in param_set_names()


def test_help_lists_the_sets():
    import re
    helps = build_parser()._subparsers._group_actions[0].choices["run"].format_help()
    helps = re.sub(r"-\s+", "-", re.sub(r"\s+", " ", helps))     # undo the wrapping
    assert "paper-magnitudes (hand-set, the default)" in helps
    assert "dem (fitted)" in helps


def test_a_fitted_set_by_name(tmp_path, monkeypatch, capsys):
    """`clog calibrate` writes a set into a temporary sets directory; `--params NAME`
    then selects it in clog run, clog validate and as calibrate's --base."""
    recs = []
    for s in (1, 2):
        d = tmp_path / f"r{s}"
        simulate(Scene(grains=3000), default_params(), seed=s).save(d)
        recs.append(str(d))
    sets = tmp_path / "sets"
    sets.mkdir()
    shutil.copy(DATA / "paper-magnitudes.toml", sets)
    assert main(["calibrate", *recs, "--out", str(sets / "fitted-test.toml"),
                 "--no-plot"]) == 0
    for extra in ("report.md",):
        (sets / extra).unlink()
    monkeypatch.setattr(P, "_sets_dir", lambda: sets)
    assert P.param_set_names() == ("fitted-test", "paper-magnitudes")
    m = P.param_set_meta("fitted-test")
    assert m["name"] == "fitted-test" and m["provenance"] == "fitted"
    assert m["records"] == recs and m["commit"] and m["date"]
    ci = m["blocking"]["p_hyd_ref"]["ci"]
    assert 0 < ci[0] < ci[1] <= 1
    _, params = load_scene_file(None, (), "fitted-test")
    assert params.blocking.p_hyd_ref == pytest.approx(m["blocking"]["p_hyd_ref"]["value"])
    assert params != default_params()
    capsys.readouterr()
    assert main(["run", "--params", "fitted-test", "--set", "fill.grains=300", "--no-plot",
                 "--out", str(tmp_path / "run")]) == 0
    import json
    rec = json.loads((tmp_path / "run" / "record.json").read_text())
    assert rec["params"]["blocking"]["p_hyd_ref"] == pytest.approx(params.blocking.p_hyd_ref)
    # a path still works, and a file beats nothing: the same values
    assert load_scene_file(None, (), sets / "fitted-test.toml")[1] == params
