"""The relax campaign's records all come from one DEM, bit for bit (PLAN.md addendum 5):
its fingerprint (calibration/data/relax_campaign/dem_bits.py, a 600-grain relaxing
multirate silo poured and discharged for 1 s) is the campaign's. A DEM change that
changes the bits fails here: the campaign then runs from a worktree at 274f08a, and
this value changes only with a dated note in the plan."""
from pathlib import Path

from script_loader import load_script

SCRIPT = Path(__file__).parents[1] / "calibration" / "data" / "relax_campaign" / "dem_bits.py"


def _mod():
    return load_script(SCRIPT)


def test_the_dem_gives_the_relax_campaigns_bits():
    m = _mod()
    assert m.fingerprint() == m.CAMPAIGN_BITS


def test_another_dem_is_refused_in_one_line(capsys, monkeypatch):
    m = _mod()
    monkeypatch.setattr(m, "fingerprint", lambda: "0123456789abcdef")
    assert m.main(["--check"]) == 1
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and "0123456789abcdef" in err[0] and m.CAMPAIGN_BITS in err[0]
    monkeypatch.setattr(m, "fingerprint", lambda: m.CAMPAIGN_BITS)
    assert m.main(["--check"]) == 0
