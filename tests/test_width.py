"""The cell's width in the model and the rule that chooses its form (the relax
campaign's plan, calibration/data/relax_campaign/PLAN.md, law change 3):

- W1, Janssen's width: pressure.reference_width W_ref, the screening lengths scaled
  with the cell's width, L (W / W_ref) (inf: off);
- W2, the wall term: flow.width_gain b, C (1 + b (W_ref / W - 1)) (0: off);
- fit_width: the four forms by AIC on the flow fit's likelihood where records hold two
  widths. Known truth, seeds explicit."""
import math

import numpy as np
import pytest

from clogmodel import default_params, physics, simulate
from clogmodel.laws import width_flow_factor, width_screening
from clogmodel.scene import SceneError
from clogmodel.scenefile import load_scene_file
from calibration.fits import calibrate
from calibration.fits.width import fit_width

BASE = default_params()
QUIET = {"release": {"enabled": False, "flush_wait": 1.5}}
CELLS = [(W, x) for W in (0.15, 0.2) for x in (0.0, 0.1)]


def _scene(W, x, grains, D=0.014):
    return load_scene_file(None, [f"silo.width={W}", f"mixture.x_hf={x}",
                                  f"fill.grains={grains}", f"silo.orifice={D}"])[0]


def test_the_width_laws_are_the_stated_ones_and_free_when_off():
    sc = _scene(0.2, 0.1, 1000)
    assert width_screening(0.04, 0.2, math.inf) == 0.04
    assert width_screening(0.04, 0.2, 0.15) == pytest.approx(0.04 * 0.2 / 0.15)
    assert width_flow_factor(0.0, 0.2, 0.15) == 1.0
    assert width_flow_factor(0.3, 0.2, 0.15) == pytest.approx(1 + 0.3 * (0.75 - 1))
    assert width_flow_factor(0.3, 0.15, 0.15) == 1.0           # 1 at the reference
    pp = BASE.pressure
    L0 = physics.screening_length(sc, pp)
    L1 = physics.screening_length(sc, pp.__class__(**{**pp.__dict__, "reference_width": 0.15}))
    assert L1 == pytest.approx(L0 * 0.2 / 0.15)
    fp = BASE.flow
    P = np.array([0.0, 300.0, 1500.0])
    w0 = physics.flow_rate(sc, fp, P)
    w2 = physics.flow_rate(sc, fp.__class__(**{**fp.__dict__, "width_gain": 0.3}), P)
    assert np.allclose(w2, w0 * (1 + 0.3 * (0.15 / 0.2 - 1)))
    # off: the bits of the law without the terms
    p_off = BASE.with_changes({"flow": {"width_gain": 0.0},
                               "pressure": {"reference_width": math.inf}})
    a, b = simulate(sc, BASE, seed=2), simulate(sc, p_off, seed=2)
    assert a.exits.equals(b.exits)


def test_a_width_gain_that_stops_the_flow_is_refused():
    p = BASE.with_changes({"flow": {"width_gain": -5.0}})    # 1 - 5 (0.75 - 1) > 0 at 20 cm
    simulate(_scene(0.2, 0.0, 300), p, seed=1)
    with pytest.raises(SceneError, match="width_gain.*silo.width = 0.05"):
        simulate(_scene(0.05, 0.0, 100), p, seed=1)            # 1 - 5 (3 - 1) < 0


def _design(changes, seed, reps=2):
    p = BASE.with_changes({**QUIET, **changes})
    return [simulate(_scene(W, x, int(3000 * W / 0.15)), p, seed=seed + 10 * i + j)
            for i, (W, x) in enumerate(CELLS) for j in range(reps)]


def _form(f):
    fm = f.data["form"]
    return fm["janssen_width"], fm["wall_term"]


def test_the_rule_finds_the_wall_term_it_was_made_with():
    """One set each: made at b = 0.3 the wall term is chosen and calibrate's Beverloo
    fit covers 0.3; made without width terms, none is chosen (20 sets each: the slow
    test)."""
    f = fit_width(_design({"flow": {"width_gain": 0.3}}, 0), BASE.with_changes(QUIET))
    assert _form(f) == (False, True), f.note
    recs = _design({"flow": {"width_gain": 0.3}}, 0)
    out = calibrate(recs, BASE.with_changes(QUIET))
    assert out["beverloo"]["width_gain"].covers(0.3)
    assert out["beverloo"].params[("flow", "width_gain")] == pytest.approx(
        out["beverloo"]["width_gain"].value)
    f0 = fit_width(_design({}, 0), BASE.with_changes(QUIET))
    assert _form(f0) == (False, False), f0.note
    assert f0.params == {("pressure", "reference_width"): math.inf,
                         ("flow", "width_gain"): 0.0}
    assert len(f0.data["forms"]) == 4
    one = fit_width([r for r in recs if r.scene.silo.width == 0.15], BASE)
    assert "one cell width" in one.note and not one.params


@pytest.mark.slow
def test_size_and_power_of_the_rule_on_the_width():
    """Guards the width rule's error rates (about 1 min): 20 model-made sets of 8
    records (15 and 20 cm, pure and 10 %), each form's truth. Made without width terms
    the wall term is chosen in at most 4; made at b = 0.3 in at least 16 (2 and 20 of
    20 on another 20 sets, seeds 1000 s + ..., before this test was written). Janssen's
    width (W1) was told apart in 5 of those 20 when it was the truth (not asserted): the
    flow barely feels a screening length that is short against the bed."""
    base = BASE.with_changes(QUIET)
    size = sum(_form(fit_width(_design({}, 5000 + 100 * s), base))[1] for s in range(20))
    power = sum(_form(fit_width(_design({"flow": {"width_gain": 0.3}}, 5000 + 100 * s),
                                base))[1] for s in range(20))
    assert size <= 4 and power >= 16, (size, power)
