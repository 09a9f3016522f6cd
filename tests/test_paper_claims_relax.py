"""The claims rows of the relaxing hydrogel contact (paper.claims_relax): computed from
the relax study's shipped records, labelled by kind, and 'no data' without records."""
import math

import numpy as np

from clogmodel import analysis, load_record
from paper.claims import Table
from paper.claims_relax import RELAX_RECORDS, relax_claims


def _rows(root=RELAX_RECORDS):
    t = Table()
    relax_claims(t, root)
    return t.frame().set_index("key")


def test_the_share_released_is_the_new_fills_count_and_labelled_calibrated():
    f = _rows()
    k = n = 0
    for s in (3, 4, 5):
        c = analysis.significant_clogs(load_record(RELAX_RECORDS / f"D11-x10-f{s}-relax-t2-p0.4"))
        k += int((c["ended"] == "released").sum())
        n += len(c)
    r = f.loc["dem_released_relax"]
    assert math.isclose(r["ours"], 100 * k / n) and r["kind"] == "calibrated"
    assert f.loc["dem_released_elastic", "kind"] == "prediction"
    assert f.loc["dem_released_elastic", "ours"] == 0.0       # no elastic stop ended itself
    for key in ("dem_duration_near_relax", "dem_restart_delay_relax", "dem_enriched_relax",
                "dem_four_relax", "dem_wh10_relax"):
        assert f.loc[key, "kind"] == "prediction"
    assert np.isfinite(f.loc["dem_duration_relax", "ours"])


def test_without_records_every_row_says_no_data(tmp_path):
    f = _rows(tmp_path)
    assert len(f) >= 11 and (f["verdict"] == "no data").all()
    assert f["source"].str.contains("relax study").all()
