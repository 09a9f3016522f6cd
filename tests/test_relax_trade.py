"""The trade's rule (calibration/data/relax_campaign/PLAN.md, addendum 4), as code:
resolved / bounded / neither, and the fills it asks for next."""
import math
from types import SimpleNamespace

import pandas as pd
import pytest

from calibration.campaign import relax_trade as T


@pytest.mark.parametrize("err, se, tol, want", [
    (0.10, 0.02, 0.05, "resolved"),      # se < err / 3: an error told from zero
    (0.10, 0.04, 0.05, "neither"),       # neither: more fills
    (0.01, 0.01, 0.05, "bounded"),       # 0.01 + 1.96 x 0.01 <= 0.05
    (0.03, 0.011, 0.05, "neither"),      # 0.03 + 0.0216 > 0.05 and se > err / 3
    (0.03, 0.0099, 0.05, "resolved"),
    (0.0, 0.0255, 0.05, "bounded"),      # the edge: 1.96 x 0.0255 = 0.04998
    (0.0, 0.0256, 0.05, "neither"),
    (math.nan, 0.01, 0.05, "neither"),
    (0.1, math.nan, 0.05, "neither"),    # one record: no se
])
def test_status_follows_the_rule(err, se, tol, want):
    assert T.status(err, se, tol) == want


def _table(**levels):
    rows = []
    for name, errs in levels.items():
        row = {"level": name, "wall_per_discharge_s": 1.0}
        for k, (e, s) in zip(T.TOLERANCE, errs):
            row[f"err_{k}"], row[f"se_{k}"] = e, s
        rows.append(row)
    return pd.DataFrame(rows)


GOOD = ((0.10, 0.01), (0.5, 0.05), (0.01, 0.005))      # resolved, resolved, bounded
OPEN = ((0.02, 0.02), (0.5, 0.05), (0.01, 0.005))      # flow neither


def test_a_dem_level_neither_asks_two_fills_of_it_and_the_reference():
    v = T.judge(_table(full=OPEN, relaxing_multirate=GOOD, elastic_multirate=OPEN))
    assert set(v[v.status == "neither"].level) == {"full", "elastic_multirate"}
    fills = {T.REFERENCE: [31, 32, 33, 34], "elastic_multirate": [31, 32, 33, 34],
             "relaxing_multirate": [31, 32]}
    # the model level's open entry asks for nothing (its runs are not the limit)
    assert T.fills_asked(v, fills) == {"elastic_multirate": [35, 36], T.REFERENCE: [35, 36]}
    assert T.fills_asked(T.judge(_table(full=OPEN, elastic_multirate=GOOD)), fills) == {}


def test_the_same_new_seeds_for_every_level_and_none_past_eight_fills():
    v = T.judge(_table(relaxing_multirate=OPEN, elastic_multirate=OPEN))
    fills = {T.REFERENCE: [31, 32, 33, 34, 35, 36], "elastic_multirate": [31, 32, 33, 34, 35, 36],
             "relaxing_multirate": [31, 32, 35, 36]}     # + the fit part's two records
    assert T.fills_asked(v, fills) == {"elastic_multirate": [37, 38],
                                       "relaxing_multirate": [37, 38], T.REFERENCE: [37, 38]}
    full = {k: s + [37, 38] for k, s in fills.items()}    # 8 each: the cap
    assert T.fills_asked(v, full) == {}


def test_the_report_names_the_open_entries_and_the_command():
    table = _table(full=GOOD, elastic_multirate=OPEN)
    v = T.judge(table)
    fills = {T.REFERENCE: [31, 32, 33, 34], "elastic_multirate": [31, 32, 33, 34]}
    a = SimpleNamespace(runs=64, params="dem")
    text = T._report(table, v, fills, T.fills_asked(v, fills), a)
    assert "elastic_multirate flow_rate (0.02 ± 0.02)" in text
    assert 'FILLS="35 36" LEVELS="elastic_multirate reference_relaxing_single"' in text
    done = T._report(_table(full=GOOD, elastic_multirate=GOOD),
                     T.judge(_table(full=GOOD, elastic_multirate=GOOD)), fills, {}, a)
    assert "Every DEM entry is resolved or bounded" in done
    capped = T._report(table, v, fills, {}, a)
    assert "At the cap" in capped and "bound 0.0592" in capped


def test_the_fit_records_on_the_relaxing_multirate_level_are_of_the_trade_scene():
    """The addendum's relaxing multirate level takes the fit part's two records of the
    trade's scene: they exist, and are 12 mm, 10 %, mu 0.2, 15 cm, 2250 grains, the
    relaxing law, the 8 s flush wait, multirate."""
    from clogmodel.record import hydrogel_law, record_meta
    for p in T.FIT_RECORDS["relaxing_multirate"]:
        m = record_meta(T.RELAX / p)
        assert m, p
        sc = m["scene"]
        assert (sc["silo"]["orifice"], sc["mixture"]["x_hf"], sc["silo"]["width"]) == \
            (0.012, 0.1, 0.15)
        assert sc["pairs"]["hf-hyd"]["friction"] == 0.2 and m["n_grains"] == 2250
        assert hydrogel_law(m) == (2.0, 0.4)
        assert m["params"]["protocol"]["flush_wait"] == 8.0
        assert m["params"]["dem"]["substeps"] > 1


def test_no_extra_fills_before_the_first_batch_is_done():
    """The rule applies after the first batch (reference and elastic 31-34, relaxing
    31-32): before, the report lists what is missing and asks for no extra fills."""
    fills = {T.REFERENCE: [31, 32], "elastic_multirate": [31, 32, 33, 34],
             "relaxing_multirate": [31]}
    assert T.batch_missing(fills) == {T.REFERENCE: [33, 34], "relaxing_multirate": [32]}
    assert T.batch_missing({T.REFERENCE: [31, 32, 33, 34], "elastic_multirate": [31, 32, 33, 34],
                            "relaxing_multirate": [31, 32]}) == {}
    table = _table(elastic_multirate=OPEN)
    text = T._report(table, T.judge(table), fills, {}, SimpleNamespace(runs=64, params="dem"),
                     T.batch_missing(fills))
    assert "The first batch is not complete" in text and "relaxing_multirate fills [32]" in text
    assert "FILLS=" not in text and "Every DEM entry" not in text
