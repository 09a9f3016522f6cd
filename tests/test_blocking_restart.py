"""The blocking law's restart term (the relax campaign's plan, addendum 7, law change 4):
both p times 1 + r exp(-n / n_r), n the grains out since the flow restarted after a
stop (>= the stop threshold); free when off. The kernel against the law on per-passage
trials, and the AIC rule's recovery on model-made records of a known law."""
import math

import numpy as np
import pytest

from calibration.data import SINCE_NONE, grains_since_restart, passage_events
from calibration.fits import fit_blocking
from clogmodel import default_params, physics, simulate
from clogmodel.laws import restart_factor
from clogmodel.scenefile import load_scene_file

BASE = default_params()
# constant p: no pressure law, no reservoir or arch (no local factors), every clog a stop
# (flushed after 1.5 s), the orifice at the reference (no D factor)
FLAT = {"flow": {"crowding": False}, "reservoir": {"enabled": False},
        "release": {"enabled": False, "flush_wait": 1.5}}


def _flat(r, n0, p=0.02):
    return BASE.with_changes({**FLAT, "blocking": {
        "pressure_dependence": False, "friction_gain": 0.0, "friction_local": False,
        "p_hyd_ref": p, "reference_orifice": 0.011, "restart_gain": r,
        "restart_grains": n0}})


def _pure(grains):
    return load_scene_file(None, ["mixture.x_hf=0", f"fill.grains={grains}",
                                  "silo.orifice=0.011"])[0]


def test_the_table_is_the_law_and_empty_when_off():
    bp = _flat(2.0, 5.0).blocking
    t = physics.restart_factors(bp, 10_000)
    n = np.arange(t.size)
    assert np.allclose(t, 1 + 2.0 * np.exp(-n / 5.0)) and t[0] == 3.0
    assert 2.0 * math.exp(-t.size / 5.0) < physics.RESTART_CUTOFF     # tabulated to the cut
    assert np.allclose(restart_factor([0, 5], 2.0, 5.0), [3.0, 1 + 2 / math.e])
    assert physics.restart_factors(_flat(0.0, 5.0).blocking, 10_000).size == 0
    assert physics.restart_factors(bp, 3).size == 4       # at most the fill's grains + 1


def test_off_is_the_laws_bits():
    sc = _pure(3000)
    a = simulate(sc, _flat(0.0, 5.0), seed=2)
    b = simulate(sc, _flat(0.0, 40.0), seed=2)
    assert a.exits.equals(b.exits) and a.clogs.equals(b.clogs)


def test_grains_since_restart_counts_from_each_stop():
    """A stop at m grains out restarts the count: the trial at i > m has i - m; a clog
    shorter than the threshold does not restart it; before the first stop: none."""
    rec = simulate(_pure(2000), _flat(0.0, 5.0, p=0.01), seed=3)
    c = rec.clogs
    m = c["n_out"].to_numpy()[c["duration"].to_numpy() >= 1.0]
    assert m.size >= 5
    got = grains_since_restart(rec, [0, m[0], m[0] + 1, m[0] + 7, m[1]])
    assert list(got) == [SINCE_NONE, SINCE_NONE, 1, 7, m[1] - m[0]]
    short = rec.clogs.assign(duration=0.5)      # no stop >= 1 s: no restart at all
    rec2 = type(rec)(rec.exits, short, rec.series, rec.meta)
    assert np.all(grains_since_restart(rec2, [m[0] + 1]) == SINCE_NONE)


def test_the_kernel_blocks_as_the_law_says_after_a_restart():
    """Per-passage trials of the model's own records, pooled by the grains since the
    restart: the blocked share in each bin within 4 binomial se of p (1 + r e^{-n/n_r})
    averaged over the bin's trials (r = 2, n_r = 5: three times p at the restart); with
    r = 0 the first bin is p (the law is flat)."""
    p, r, n0 = 0.02, 2.0, 5.0
    for rr in (r, 0.0):
        ev = [passage_events(simulate(_pure(4000), _flat(rr, n0, p), seed=s)) for s in range(8)]
        n = np.concatenate([e["since"].to_numpy() for e in ev])
        b = np.concatenate([e["blocked"].to_numpy() for e in ev])
        for lo, hi in ((1, 3), (4, 8), (9, 20), (40, SINCE_NONE)):
            sel = (n >= lo) & (n < hi) if hi < SINCE_NONE else (n >= lo)
            want = float(np.mean(p * restart_factor(np.minimum(n[sel], 10_000), rr, n0)))
            got = b[sel].mean()
            se = math.sqrt(want * (1 - want) / sel.sum())
            assert abs(got - want) < 4 * se, (rr, lo, hi, got, want, se, sel.sum())


def _restart_chosen(f) -> bool:
    t = f.data["blocking_forms"]
    return bool(t.loc[f.data["blocking_form"], "restart"])


def test_the_rule_finds_the_restart_it_was_made_with():
    """Made at r = 1, n_r = 5 (pure fills, 24 records of 3000 grains: about 1500
    stops), the restart is chosen and its intervals cover both; made without, it is not
    chosen and the set says r = 0 (tested, not kept). With 8 such records the power is
    modest (chosen in 2 of 3 designs tried, one interval of n_r missing 5)."""
    def design(r):
        return [simulate(_pure(3000), _flat(r, 5.0), seed=700 + i) for i in range(24)]
    f = fit_blocking(design(1.0), _flat(0.0, 10.0), selection="aic")
    assert _restart_chosen(f), f.note
    assert f["restart_gain"].covers(1.0) and f["restart_grains"].covers(5.0), \
        (f["restart_gain"], f["restart_grains"])
    assert f.params[("blocking", "restart_gain")] == pytest.approx(f["restart_gain"].value)
    f0 = fit_blocking(design(0.0), _flat(0.0, 10.0), selection="aic")
    assert not _restart_chosen(f0), f0.note
    assert f0.params[("blocking", "restart_gain")] == 0.0
