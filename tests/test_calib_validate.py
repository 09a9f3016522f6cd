"""`clog validate`: the true parameters pass, clearly wrong ones fail."""
from clogmodel import Scene, default_params, simulate
from clogmodel.cli import main
from calibration.validate import validate

BASE = default_params()


def test_true_params_pass_wrong_fail():
    recs = [simulate(Scene(), BASE, seed=s) for s in (31, 32)]
    rows = validate(recs, BASE, n_seeds=4, seed=5)
    assert [r[0] for r in rows] == ["avalanche sizes", "X_hf in arches", "clog durations",
                                    "W(h)", "P(h)"]
    assert all(r[3] for r in rows), rows
    wrong = BASE.with_changes({"blocking": {"p_hyd_ref": 0.1, "p_hf_ref": 0.2}})
    rows = validate(recs, wrong, n_seeds=4, seed=5)
    assert rows[0][3] is False and rows[1][3] is False
    slow = BASE.with_changes({"flow": {"beverloo_c": 3.0}})
    rows = {r[0]: r for r in validate(recs, slow, n_seeds=4, seed=5)}
    assert rows["W(h)"][3] is False and rows["P(h)"][3] is True
    janssen = BASE.with_changes({"pressure": {"screening_length_hard": 0.02}})
    assert {r[0]: r for r in validate(recs, janssen, n_seeds=2, seed=5)}["P(h)"][3] is False


def test_cli_validate(tmp_path, capsys):
    d = tmp_path / "r"
    simulate(Scene(), BASE, seed=33).save(d)
    p = tmp_path / "wrong.toml"
    p.write_text("[blocking]\np_hyd_ref = 0.1\np_hf_ref = 0.2\n")
    assert main(["validate", str(p), str(d), "--seeds", "3", "--plots", str(tmp_path)]) == 1
    assert "FAIL" in capsys.readouterr().out
    assert (tmp_path / "validate_overlays.png").read_bytes()[:4] == b"\x89PNG"
    assert main(["validate", str(p), str(tmp_path / "missing")]) == 2
