"""The blocking law's crowding term and the rule that chooses the law's form (the relax
campaign's plan, calibration/data/relax_campaign/PLAN.md, law change 2):

- blocking.near_hard_gain g: both p times exp(g (n/R - x_hf)), n of the reservoir's R
  grains hard as a grain arrives; 1 at the fill's share, free when off;
- fit_blocking(selection="aic"): every identifiable combination of the law's parts
  fitted on the same trials, the lowest AIC taken (the fewest parameters within 2).
Known truth, seeds explicit."""
import math

import numpy as np
import pytest

from clogmodel import default_params, physics, simulate
from clogmodel.scene import SceneError
from clogmodel.scenefile import load_scene_file
from calibration.fits import fit_blocking
from calibration.fits.blocking_forms import TERMS, blocking_forms

BASE = default_params()
QUIET = {"flow": {"crowding": False}, "release": {"enabled": False, "flush_wait": 1.5}}
BLOCK = {"pressure_dependence": False, "orifice_length": 0.5e-3, "friction_gain": 60.0,
         "friction_local": False}
CELLS = [(D, x, mu) for D in (0.0110, 0.0120) for x in (0.05, 0.1) for mu in (0.1, 0.3)]
GAIN = 6.0        # the crowding of the model-made records that have it
# records whose stops are all shorter than the threshold: no restart covariate, so the
# crowding's and the local friction's tests fit the 32 forms without the restart term
# (tests/test_blocking_restart.py tests that term; the 64 forms double these tests' time)
NO_RESTART = {"analysis": {"stop_threshold": 1e3}}


def _scene(D, x, mu, grains):
    return load_scene_file(None, [f"silo.orifice={D}", f"mixture.x_hf={x}",
                                  f"fill.grains={grains}", f"pairs.hyd-hf.friction={mu}"])[0]


def _bp(**kw):
    return BASE.with_changes({"blocking": {**BLOCK, **kw}}).blocking


def test_crowding_factor_is_the_stated_law_and_free_when_off():
    sc = _scene(0.012, 0.1, 0.3, 1000)
    R = physics.reservoir_size(sc, BASE.reservoir.radius)
    share = np.arange(R + 1) / R
    crowd = physics.local_friction_factors(sc, _bp(near_hard_gain=GAIN), R)
    assert np.allclose(crowd, np.exp(GAIN * (share - 0.1)))
    assert crowd[round(0.1 * R)] == pytest.approx(math.exp(GAIN * (round(0.1 * R) / R - 0.1)))
    # with the local friction: the product of the two factors
    fric = physics.local_friction_factors(sc, _bp(friction_local=True), R)
    both = physics.local_friction_factors(sc, _bp(friction_local=True, near_hard_gain=GAIN), R)
    assert np.allclose(both, fric * crowd)
    # off: no table (the kernels then skip the lookup); nothing to crowd without hard
    # grains or a reservoir
    assert physics.local_friction_factors(sc, _bp(), R).size == 0
    assert physics.local_friction_factors(_scene(0.012, 0.0, 0.3, 1000),
                                          _bp(near_hard_gain=GAIN), R).size == 0
    assert physics.local_friction_factors(sc, _bp(near_hard_gain=GAIN), 0).size == 0
    # an extreme gain is capped, never inf or nan
    big = physics.local_friction_factors(sc, _bp(near_hard_gain=50.0), R)
    assert np.all(np.isfinite(big)) and np.all(big > 0)


def test_crowding_needs_the_reservoir():
    p = BASE.with_changes({"reservoir": {"enabled": False}, "flow": {"crowding": False},
                           "blocking": {"near_hard_gain": 2.0}})
    with pytest.raises(SceneError, match="near_hard_gain.*reservoir"):
        simulate(_scene(0.012, 0.1, 0.3, 500), p, seed=1)


def test_crowding_clogs_a_crowded_orifice_sooner():
    """g > 0 blocks more at a mixture (the reservoir holds more hard grains than the
    fill's share as often as fewer, and the factor is convex); g = 0 is the law's bits."""
    sc = _scene(0.012, 0.1, 0.2, 3000)
    p0 = BASE.with_changes({**QUIET, "blocking": BLOCK})
    g0 = BASE.with_changes({**QUIET, "blocking": {**BLOCK, "near_hard_gain": 0.0}})
    a, b = simulate(sc, p0, seed=5), simulate(sc, g0, seed=5)
    assert a.exits.equals(b.exits)
    pg = BASE.with_changes({**QUIET, "blocking": {**BLOCK, "near_hard_gain": 20.0}})
    n0 = sum(len(simulate(sc, p0, seed=s).clogs) for s in range(6))
    ng = sum(len(simulate(sc, pg, seed=s).clogs) for s in range(6))
    assert ng > 1.2 * n0, (n0, ng)


def _design(g, grains, seed, restarts=False):
    p = BASE.with_changes({**QUIET, **({} if restarts else NO_RESTART),
                           "blocking": {**BLOCK, "near_hard_gain": g}})
    return [simulate(_scene(D, x, mu, grains), p, seed=seed + i)
            for i, (D, x, mu) in enumerate(CELLS)]


BASE_FIT = BASE.with_changes({**QUIET, "blocking": {**BLOCK, "friction_gain": 0.0}})


def _crowding_chosen(f) -> bool:
    t = f.data["blocking_forms"]
    return bool(t.loc[f.data["blocking_form"], "near_hard"])


def test_the_forms_are_every_identifiable_combination():
    f = fit_blocking(_design(0.0, 600, 400, restarts=True), BASE_FIT, selection="aic")
    t = f.data["blocking_forms"]
    # two frictions: no saturation; two orifices: the stretch; the rest identifiable
    # (the restart too: the records' stops restart the flow)
    assert len(t) == 32 and not t["saturation"].any() and t["restart"].any()
    assert len({tuple(r) for r in t[list(TERMS)].itertuples(index=False)}) == 32
    assert np.all(np.isfinite(t["aic"])) and list(t["aic"]) == list(2 * t["k"] + 2 * t["nll"])
    with pytest.raises(ValueError, match="selection"):
        fit_blocking(_design(0.0, 300, 1), BASE_FIT, selection="bic")


def test_the_rule_finds_the_crowding_it_was_made_with():
    """One set each (1000 grains per cell): made at g = 6 the crowding is chosen and its
    interval covers 6; made without it, it is not chosen (the rule's size and power over
    20 sets each: the slow test below)."""
    f = fit_blocking(_design(GAIN, 1000, 400), BASE_FIT, selection="aic")
    assert _crowding_chosen(f), f.note
    assert f["near_hard_gain"].covers(GAIN)
    assert f.params[("blocking", "near_hard_gain")] == pytest.approx(f["near_hard_gain"].value)
    f0 = fit_blocking(_design(0.0, 1000, 400), BASE_FIT, selection="aic")
    assert not _crowding_chosen(f0), f0.note
    assert f0.params[("blocking", "near_hard_gain")] == 0.0     # tested, not kept


@pytest.mark.slow
def test_size_and_power_of_the_rule_on_the_crowding():
    """Guards the rule's error rates on the crowding term (about 6 min): over 20
    model-made sets of 8 records (2000 grains a cell), made without it the crowding is
    chosen in at most 4 (AIC's size for one parameter, LR > 4: about 5 % alone, more
    with the other parts competing), made at g = 6 in at least 16 (its power). At 1000
    grains a cell (the fast test's design) the power was 14 of 20, the size 0 of 20."""
    size = sum(_crowding_chosen(fit_blocking(_design(0.0, 2000, 3000 + 20 * i), BASE_FIT,
                                             selection="aic")) for i in range(20))
    power = sum(_crowding_chosen(fit_blocking(_design(GAIN, 2000, 3000 + 20 * i), BASE_FIT,
                                              selection="aic")) for i in range(20))
    assert size <= 4 and power >= 16, (size, power)


def test_the_rule_finds_the_local_friction_and_keeps_w_in_its_range():
    """Made with the friction on the local share (w = 1, gain 60): the rule takes a
    local form, w within [0, 1] and its interval (or its bound) at 1, the gain covered."""
    p = BASE.with_changes({**QUIET, **NO_RESTART,
                           "blocking": {**BLOCK, "friction_local": True}})
    recs = [simulate(_scene(D, x, mu, 1000), p, seed=400 + i)
            for i, (D, x, mu) in enumerate(CELLS)]
    f = fit_blocking(recs, BASE_FIT, selection="aic")
    t = f.data["blocking_forms"]
    assert bool(t.loc[f.data["blocking_form"], "local"]), f.note
    assert f.params[("blocking", "friction_local")] is True
    w = f.params[("blocking", "local_weight")]
    assert 0.0 <= w <= 1.0
    assert w == 1.0 or f["local_weight"].covers(1.0), (w, f.note)
    assert f["friction_gain"].covers(60.0)
