"""The release law's form, chosen by the rule fixed in
calibration/data/relax_campaign/PLAN.md (the lowest AIC; within 2 of it the fewest
parameters), recovered from model-made records of a known law: the duration law
(Lomax or exponential), what the hard factor counts (the arch and the next shell, or
the arch alone) and the permanence's rise per hard arch grain.

Size and power (the slow test, 20 sets of 8 discharges, ~670 clogs a set, seeded): the
plan asks the true form in at least 80 % of the sets; a Lomax law with tail 1.5 must
not be taken for the exponential in more than 20 %."""
import pytest

from clogmodel import Scene, simulate
from clogmodel.params import default_params
from calibration.fits import fit_release
from calibration.fits.release import choose_form

BASE = default_params()
TRUTHS = {   # (the law's changes to the built-in one, its form)
    "lomax-shell": ({}, ("lomax", "shell", True)),
    "exponential-arch": ({"tail_exponent": float("inf"), "shell_weight": 0.0},
                         ("exponential", "arch", True)),
}


def _forms(changes, sets, per_set=8):
    p = BASE.with_changes({"release": changes, "flow": {"crowding": False}})
    out = []
    for k in range(sets):
        recs = [simulate(Scene(grains=4000), p, seed=1000 * k + s) for s in range(per_set)]
        f = fit_release(recs, BASE)
        out.append((f.data["form"]["dist"], f.data["form"]["count"],
                    f.data["form"]["perm_hard"]))
    return out


def test_the_rule_takes_the_fewest_parameters_within_two():
    import pandas as pd
    t = pd.DataFrame({"k": [5, 4, 3, 2], "aic": [100.0, 101.5, 103.0, float("nan")]})
    assert choose_form(t) == 1          # 101.5 is within 2 of 100 with fewer parameters
    t.loc[1, "aic"] = 102.5
    assert choose_form(t) == 0


@pytest.mark.parametrize("name", sorted(TRUTHS))
def test_the_duration_law_and_the_hard_count_are_recovered(name):
    changes, (dist, count, _) = TRUTHS[name]
    got = _forms(changes, 4)
    assert all(g[:2] == (dist, count) for g in got), got


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(TRUTHS))
def test_size_and_power_of_the_form_rule(name):
    """Guards the plan's recovery rule: the true form in >= 80 % of 20 sets, and the
    Lomax tail not taken for the exponential in more than 20 % (measured: 16 and 18 of
    20 exact, the duration law and the count right in all 40)."""
    changes, truth = TRUTHS[name]
    got = _forms(changes, 20)
    assert sum(g == truth for g in got) >= 16, got
    if truth[0] == "lomax":
        assert sum(g[0] == "exponential" for g in got) <= 4, got


def test_the_model_draws_the_exponential_limit_and_weighs_the_shell():
    """tail_exponent = inf: the release times of clogs without hard grains are
    exponential of mean ``scale`` (KS); shell_weight = 0: a hard grain of the next shell
    no longer lengthens a clog, one in the arch still does by hard_factor."""
    import numpy as np
    import pandas as pd
    from scipy import stats
    inf = float("inf")
    p = BASE.with_changes({"release": {"permanent_soft": 0.0, "permanent_per_hard": 0.0,
                                       "tail_exponent": inf, "flush_wait": inf,
                                       "scale": 0.8},
                           "flow": {"crowding": False}})
    d = np.concatenate([simulate(Scene(x_hf=0.0, grains=4000), p, seed=s).clogs["duration"]
                        for s in range(3)])
    assert len(d) > 150
    assert stats.kstest(d, "expon", args=(0.0, 0.8)).pvalue > 0.01
    assert abs(d.mean() - 0.8) < 3 * 0.8 / np.sqrt(len(d))
    q = p.with_changes({"release": {"shell_weight": 0.0, "hard_factor": 3.0}})
    c = pd.concat([simulate(Scene(grains=4000), q, seed=s).clogs for s in range(6)])
    arch0 = c[c["arch_hard"] == 0]
    alone, shell = arch0[arch0["shell_hard"] == 0], arch0[arch0["shell_hard"] > 0]
    assert len(alone) > 30 and len(shell) > 30
    # the shell's hard grains leave the mean at the scale; were they counted, x3 each
    assert stats.mannwhitneyu(alone["duration"], shell["duration"]).pvalue > 0.01
    assert shell["duration"].mean() < 1.6 * 0.8
