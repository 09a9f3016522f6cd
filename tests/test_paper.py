"""`clog paper --quick`: every figure drawn from cached data, the claims table honest."""
import pandas as pd

from clogmodel.cli import main
from paper.figures import FIGURES


def test_paper_quick(tmp_path, capsys):
    out = tmp_path / "paper"
    assert main(["paper", "--out", str(out), "--quick", "--quiet"]) == 0
    report = (out / "report.md").read_text()
    for name in FIGURES:
        png = out / f"{name}.png"
        assert png.read_bytes()[:4] == b"\x89PNG"
        assert f"]({name}.png)" in report
    claims = pd.read_csv(out / "claims.csv")
    assert set(claims.verdict) <= {"agrees", "disagrees", "no data"}
    assert (claims.verdict == "agrees").sum() >= len(claims) // 2
    # DEM-only claims say they lack data rather than inventing a value
    assert claims.loc[claims.claim.str.contains("overlap"), "verdict"].item() == "no data"
    # figures are data in, picture out: a second run loads the cached tables
    manifest = (out / "data" / "manifest.json").stat().st_mtime_ns
    assert main(["paper", "--out", str(out), "--quick", "--quiet"]) == 0
    assert (out / "data" / "manifest.json").stat().st_mtime_ns == manifest
