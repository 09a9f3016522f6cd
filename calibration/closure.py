"""The arch sites' law closed on the model's own local shares.

:func:`calibration.fits.fit_arch_sites` fits the sites' law, each other site of an arch
hard with the weight x r(D) / (x r(D) + 1 - x), on the DEM's own hard share x of the
grains near the orifice as each clog came. The reduced model draws the sites at *its*
share there, and its clogs come where fewer hard grains crowd the orifice than a DEM's
do, more so the wider the orifice (on the campaign's fit records 0.112 against the
DEM's 0.119 at 10 % hard, 0.122 against 0.136 at 13 mm), so a law right for the DEM's
shares is not right for the model's: its X_hf read 0.03-0.05 low at 12 mm (mu 0.3)
and 13 mm on the very records it was fitted to.

:func:`site_closure` re-estimates the law's level and rise with D so that the model's
own arches hold the DEM's hard sites, scene by scene (indirect inference): the model
runs on every fit record's scene and span, and the shift (a, b) of the log site ratio,
log r(D) + a + b (D - D_ref)/mm, is the maximum-likelihood one for the DEM's hard sites
of each scene, a binomial count on the model's site share of that scene shifted on the
logit scale, which is exact for each site and close for a scene's mixture of shares;
the runs are repeated at the shifted law until the shift moves by less than a tenth of
its standard error. It adds no parameter: r and its e-folding length take other values.

Reads records and parameters; the model's runs come from the ``runs`` callable it is
given (:func:`calibration.validate.model_runs`, through the engine registry).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from clogmodel import analysis
from clogmodel.params import Params
from clogmodel.record import Record
from clogmodel.stats import Z95
from clogmodel.validity import coordinates

from .data import other_arch_sites
from .fits import Estimate

__all__ = ["SiteClosure", "close_params", "closed_sites", "closure_meta", "closure_shift",
           "scene_sites", "site_closure"]

MAX_ITER = 4           # passes of model runs at most (the shift settles in 2-3)
SETTLE = 0.1           # stop when the shift moves by less than this many se


@dataclass(frozen=True)
class SiteClosure:
    """The shift of the sites' law: log r(D) + a + b (D - D_ref) [mm], ``cov`` its 2x2
    covariance (b's row and column 0 when the law has no rise with D), the closed
    ``params``, the passes of model runs it took, and per scene (D [m], DEM hard sites, DEM
    sites, the model's site share before and after, x_hf [-], mu_hyd-hf [-])."""
    a: float
    b: float
    cov: np.ndarray
    params: Params
    iterations: int
    scenes: tuple


def scene_sites(records: list[Record]) -> tuple[int, int]:
    """(hard sites, sites) besides the completing grain over the significant clogs of
    ``records`` (:func:`calibration.data.other_arch_sites`), pooled."""
    h = n = 0
    for r in records:
        o = other_arch_sites(r, analysis.significant_clogs(r))
        if o is not None:
            h += int(o[1].sum())
            n += int(o[2].sum())
    return h, n


def closed_sites(params: Params, a: float, b: float) -> Params:
    """``params`` with its sites' law shifted: site_ratio times e^a, and 1/
    site_ratio_length [1/m] plus b [1/mm] (b = 0 keeps the length, infinite ones
    too). A shift that would make the ratio fall with D is refused (ValueError)."""
    ap = params.arch
    change = {"site_ratio": ap.site_ratio * math.exp(a)}
    if b:
        inv = (0.0 if math.isinf(ap.site_ratio_length) else 1.0 / ap.site_ratio_length) \
            + b * 1e3
        if not inv > 0:
            raise ValueError(f"the closed sites' law would fall with D (1/length = "
                             f"{inv:.3g} /m): not a law of the model")
        change["site_ratio_length"] = 1.0 / inv
    return params.with_changes({"arch": change})


def _shift(H, N, q, dD, slope: bool):
    """Maximum-likelihood (a, b) and covariance of hard sites H of N at
    logit(q) + a + b dD (Newton on the concave binomial log-likelihood)."""
    off = np.log(q / (1 - q))
    X = np.column_stack([np.ones_like(dD), dD]) if slope else np.ones((dD.size, 1))
    th = np.zeros(X.shape[1])
    for _ in range(50):
        p = 1.0 / (1.0 + np.exp(-(off + X @ th)))
        g = X.T @ (H - N * p)
        Hm = (X * (N * p * (1 - p))[:, None]).T @ X
        step = np.linalg.solve(Hm, g)
        th = th + step
        if np.max(np.abs(step)) < 1e-12:
            break
    cov = np.linalg.inv(Hm)
    if not slope:
        th, cov = np.r_[th, 0.0], np.array([[cov[0, 0], 0.0], [0.0, 0.0]])
    return th, cov


def site_closure(groups: list[list[Record]], params: Params,
                 runs: Callable[..., list], n_seeds: int = 40,
                 seed: int = 0, spans: list[list[Record]] | None = None) -> SiteClosure:
    """Close the sites' law of ``params`` on the model's own arches (see the module).

    groups: the fit records, one list per scene (records of one scene pooled);
    runs(records, params, n_seeds=..., seed=...): the model's runs on each record's
    scene and span, one list per record; n_seeds runs per record, seeded by ``seed``
    (the same seed, the same closure); spans: the records the model runs on, one list
    per scene as ``groups`` (default: the groups themselves): records the model made on
    a DEM record's scene and span are run on that DEM record, whose span they stand
    for (a run over a made record's own span, to its end, covers a little less of
    the bed than the DEM's record did). The rise with
    D is shifted only where the law has one (a finite site_ratio_length) and the
    scenes span two orifices. Raises ValueError without two scenes of arch sites, with
    the sites all of one species, or where the model's arches give no shift."""
    spans, D, H, N = _scene_counts(groups, spans)
    dD = (D - params.blocking.reference_orifice) * 1e3
    slope = math.isfinite(params.arch.site_ratio_length)
    a = b = 0.0
    for it in range(1, MAX_ITER + 1):
        q = _shares(spans, closed_sites(params, a, b), runs, n_seeds, seed)
        first = q if it == 1 else first
        use = (q > 0) & (q < 1)      # the scenes where the model holds both species
        if use.sum() < 2:
            raise ValueError(f"the model's arches hold both species in {use.sum()} "
                             "scene(s): the closure needs two")
        try:
            th, cov = _shift(H[use], N[use], q[use], dD[use],
                             slope and np.unique(dD[use]).size > 1)
        except np.linalg.LinAlgError:
            raise ValueError("the DEM's arch sites do not fix the shift (a singular "
                             "information matrix)") from None
        a, b = a + th[0], b + th[1]
        se = np.sqrt(np.maximum(np.diag(cov), 0.0))
        if np.all(np.abs(th) <= SETTLE * np.where(se > 0, se, np.inf)):
            break
    p = closed_sites(params, a, b)
    after = _shares(spans, p, runs, n_seeds, seed)
    scenes = tuple((float(D[i]), int(H[i]), int(N[i]), float(first[i]), float(after[i]),
                    *_labels(spans[i][0].scene)) for i in range(D.size))
    return SiteClosure(a=float(a), b=float(b), cov=cov, params=p, iterations=it,
                       scenes=scenes)


def _labels(scene) -> tuple[float, float]:
    """(x_hf [-], soft-hard friction [-]) of a scene (:func:`clogmodel.validity.
    coordinates`), the labels of its row."""
    co = coordinates(scene)
    return float(co["mixture.x_hf"]), float(co["mu_soft_hard"])


def _scene_counts(groups, spans):
    """The scenes with arch sites: (their span groups, orifice D [m], DEM hard sites,
    DEM sites) as arrays; refuses fewer than two scenes or sites of one species."""
    spans = groups if spans is None else spans
    if len(spans) != len(groups):
        raise ValueError(f"{len(spans)} span groups for {len(groups)} scenes")
    data = [(sp, *scene_sites(g)) for g, sp in zip(groups, spans)]
    data = [(sp, h, n) for sp, h, n in data if n > 0]
    if len(data) < 2:
        raise ValueError(f"{len(data)} scene(s) with arch sites: the closure needs two")
    H = np.array([h for _, h, _ in data], float)
    N = np.array([n for _, _, n in data], float)
    if H.sum() <= 0 or H.sum() >= N.sum():
        raise ValueError("the DEM's other arch sites are all of one species: nothing to close")
    D = np.array([sp[0].scene.silo.orifice for sp, _, _ in data])
    return [sp for sp, _, _ in data], D, H, N


def _shares(spans, params: Params, runs, n_seeds: int, seed: int) -> np.ndarray:
    """The model's share of hard sites per scene, scene i seeded ``seed + 1000 i``
    (the same streams at every pass: the passes differ by the law alone)."""
    return np.array([_model_share(g, params, runs, n_seeds, seed + 1000 * i)
                     for i, g in enumerate(spans)])


def _model_share(group: list[Record], params: Params, runs, n_seeds: int,
                 seed: int) -> float:
    """The model's share [-] of hard sites besides the completing grain over its runs
    on the scene of ``group`` (nan without sites)."""
    sims = runs(group, params, n_seeds=n_seeds, seed=seed)
    h, n = scene_sites([s for per in sims for s in per])
    return h / n if n else math.nan


def closure_shift(meta: dict) -> tuple[float, float] | None:
    """(a, b) [-, 1/mm] of a parameter set's closed sites' law from its [meta] table
    (``arch_sites_closure``, written by make_dem_set.py); None for a set without one."""
    c = meta.get("arch_sites_closure")
    if not c:
        return None
    return float(c["log_shift"]["value"]), float(c["slope_shift"]["value"])


def close_params(records: list[Record], params: Params, runs: Callable[..., list],
                 n_seeds: int = 40, seed: int = 0) -> tuple[Params, dict]:
    """``params`` with its sites' law closed on the model's runs over ``records``
    (grouped by scene, :func:`site_closure`), and the [meta] table that says so
    (:func:`closure_meta`). Raises ValueError where the records cannot close it."""
    from .validate import group_by_scene
    groups = [[records[i] for i in g] for g in group_by_scene(records)]
    c = site_closure(groups, params, runs, n_seeds=n_seeds, seed=seed)
    return c.params, closure_meta(c, params, n_seeds)


def closure_meta(c: SiteClosure, fitted: Params, n_seeds: int) -> dict:
    """The [meta] table of a closure: the shift (a, b) and the closed site_ratio and
    site_ratio_length with 95 % intervals (Wald, on the log ratio and on 1/length),
    the analytic fit's values (``fitted``'s), and per mixture scene the DEM's sites and
    the model's share of hard ones before and after."""
    sa, sb = (math.sqrt(max(v, 0.0)) for v in np.diag(c.cov))
    ap0, ap = fitted.arch, c.params.arch
    rows = [row for row in c.scenes if row[3] > 0]      # the mixtures
    n = sum(row[2] for row in rows)
    r, L = ap.site_ratio, ap.site_ratio_length
    if math.isfinite(L) and sb > 0:
        inv = 1e-3 / L                                  # [1/mm]
        lo, hi = inv - Z95 * sb, inv + Z95 * sb
        length = Estimate(L, sb * L * L * 1e3, (1e-3 / hi, 1e-3 / lo if lo > 0 else math.inf),
                          n, "m", f"analytic fit {ap0.site_ratio_length:.4g} m")
    else:
        length = Estimate(L, 0.0, (L, L), n, "m", f"analytic fit {ap0.site_ratio_length:.4g} m")
    return {
        "note": ("the sites' law closed on the model's own local shares "
                 "(calibration/closure.py): log r(D) + a + b (D - D_ref)/mm, (a, b) the "
                 "maximum-likelihood shift for the DEM's hard arch sites per fitted scene "
                 f"on the model's own ({n_seeds} runs per record, {c.iterations} "
                 "passes); the analytic fit's values under [meta.arch_sites]"),
        "log_shift": Estimate(c.a, sa, (c.a - Z95 * sa, c.a + Z95 * sa), n, "", "a").as_dict(),
        "slope_shift": Estimate(c.b, sb, (c.b - Z95 * sb, c.b + Z95 * sb), n, "1/mm",
                                "b (0: the law has no rise with D)").as_dict(),
        "site_ratio_at_reference": Estimate(
            r, r * sa, (r * math.exp(-Z95 * sa), r * math.exp(Z95 * sa)), n, "",
            f"analytic fit {ap0.site_ratio:.4g}").as_dict(),
        "site_ratio_length": length.as_dict(),
        # per fitted mixture scene: the DEM's hard sites of its sites, and the model's
        # share of hard sites before and after the closure
        "scenes": {k: [row[i] for row in rows] for i, k in enumerate(
            ("orifice", "dem_hard_sites", "dem_sites", "model_share_before",
             "model_share_after", "x_hf", "mu_soft_hard"))},
    }
