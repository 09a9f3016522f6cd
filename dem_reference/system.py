"""Python side of the DEM: settings, materials, the time-step limit, and
:class:`System` (state + kernels for a set of grains in the quasi-2D cell).

SI units throughout: [m], [s], [kg], [Pa], [N].
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numba
import numpy as np

from clogmodel.scene import Scene, SceneError, check_value

from . import kernels as K
from .contact import (damping_beta, effective_shear, effective_youngs, hertz_contact_time,
                      hertz_prefactors, rayleigh_time)

__all__ = ["DEMSettings", "DEMError", "DEMSettingsError", "System", "time_step_limit",
           "slow_step_limit", "resolve_dt", "resolve_steps", "materials_from_scene", "relax_tables",
           "overlap_limits", "guard_text", "stored_normal_energy"]


class DEMSettingsError(SceneError):
    """A DEM setting outside its allowed range (one line)."""


class DEMError(RuntimeError):
    """A run that went unphysical: names the grain, its partner and the time."""

    def __init__(self, message, grain=-1, partner=-1, t=math.nan, status=0):
        super().__init__(message)
        self.grain = grain
        self.partner = partner
        self.t = t
        self.status = status


# adaptive neighbour lists (DEMSettings.neighbor_lists): a grain fast at a rebuild gets the
# margin it covers in this many steps at its speed [-], at most this many skins [-]. On
# the paper's 10,000-grain packing discharging (1500 steps, the grains' paths replayed):
# one rebuild every 6.3 steps with skin / 2 for all, triggered by the grains falling
# through the orifice at 1-1.6 m/s; every 23 steps with these, about 22 grains fast.
LIST_MARGIN_STEPS = 40.0
LIST_MARGIN_MAX = 2.0


@dataclass(frozen=True)
class DEMSettings:
    """Numerical settings of the DEM (SI units).

    dt: time step [s]; None takes ``dt_safety`` times the stable limit
        (:func:`time_step_limit`); a dt above the limit is refused.
    dt_safety: fraction of the limit used when dt is None [-], in (0, 1].
    impact_speed: reference impact speed of the Hertz contact-time criterion [m/s].
    rayleigh_fraction: the limit is at most this fraction of the Rayleigh time [-].
    collision_steps: the limit resolves the shortest Hertz contact in at least
        this many steps [-].
    skin: Verlet skin [m]; None: 0.2 d.
    max_neighbors: slots per grain in the neighbour list.
    max_overlap: the overlap guard: largest allowed overlap / (R_i + R_j) (wall: / 2R)
        [-]; above it the run stops with a :class:`DEMError`. None (default): derived
        from the physics per species pair and wall (:func:`overlap_limits`: the static
        Hertz overlap under three times the mean bottom contact force of the column, or
        the impact overlap of a grain falling from the top, whichever is larger, capped
        at 0.5) so that every scene of the paper runs (its settled 10,000-grain packing
        has pair overlaps up to 24-27 % of d at the bottom) and a blow-up still stops;
        the record's meta ``overlap_guard`` says what was used. A number: that one
        limit for every contact (the guard before: 0.2; the shipped data: 0.3).
    v_moving: a grain faster than this counts as moving (for the grain that
        completed an arch) [m/s].
    substeps: multirate time integration (multiple time steps, kernels ``_substeps``):
        the stiff contacts (hard-hard, hard-wall) advance in ``substeps`` sub-steps of
        dt inside each step of ``substeps`` x dt, the soft ones (every contact of a
        hydrogel grain, the hard grains' contacts with hydrogel grains included) once
        per step. None (default): as many as the slow contacts allow, dt_safety x
        :func:`slow_step_limit` / dt rounded down, when the scene has both species and
        that is at least 2 (the paper's materials: 8; a scene of one species runs single
        rate); 1: single rate; k >= 2: k sub-steps, refused when k dt is above the slow
        limit. What it costs and gains: docs/dem.md ("Multirate time steps"),
        tests/test_dem_multirate.py and bench/bench_dem.py.
    neighbor_lists: "adaptive" (default): each grain's partners in index order and a
        margin per grain, skin / 2 or, for a grain that is fast at the build, the
        distance it covers in LIST_MARGIN_STEPS steps (at most LIST_MARGIN_MAX skins):
        the grains falling through the orifice no longer trigger a rebuild every few
        steps. "index": index order, skin / 2 for every grain (the same bits as
        "adaptive", more rebuilds: what the tests compare it with). "fixed": one
        skin, partners in the cells' order: the DEM before 2026-12-25, whose records
        it makes again bit for bit (a record or checkpoint without this setting was
        made with it). docs/dem.md ("Neighbour lists").
    threads: numba threads (None: leave numba's setting); results do not depend on it.
        Default 1: the step loop opens two parallel regions per step (pair pass,
        gather), and on a loaded machine a second thread waits for a time slice at
        each. Measured on the shared 2-core dev box (bench/bench_dem.py, omp layer,
        half neighbour list): 600 grains 9.4-9.7e6 grain-steps/s on 1 thread,
        10.7-14.5e6 on 2; 3000 grains 7.1-8.6e6 on 1, 11.7-16.6e6 on 2 (far less
        when the other core is busy); numba's default TBB layer was 5x slower, so
        a System on more than one thread makes OpenMP numba's first choice unless
        the user chose a layer (kernels.prefer_openmp; GNU OpenMP is not
        fork-safe: fork no process after such a run, use spawn).
    """
    dt: float | None = None
    dt_safety: float = 1.0
    impact_speed: float = 1.0
    rayleigh_fraction: float = 0.2
    collision_steps: float = 20.0
    skin: float | None = None
    max_neighbors: int = 32
    max_overlap: float | None = None
    v_moving: float = 0.01
    threads: int | None = 1
    substeps: int | None = None
    neighbor_lists: str = "adaptive"

    def __post_init__(self):
        f = "dem"
        if self.dt is not None:
            check_value(f"{f}.dt", self.dt, 0, 1, lo_open=True, unit="s")
        check_value(f"{f}.dt_safety", self.dt_safety, 0, 1, lo_open=True)
        check_value(f"{f}.impact_speed", self.impact_speed, 0, 1e3, lo_open=True, unit="m/s")
        check_value(f"{f}.rayleigh_fraction", self.rayleigh_fraction, 0, 1, lo_open=True)
        check_value(f"{f}.collision_steps", self.collision_steps, 5, 1e6)
        if self.skin is not None:
            check_value(f"{f}.skin", self.skin, 0, 1, lo_open=True, unit="m")
        if not isinstance(self.max_neighbors, int) or not 4 <= self.max_neighbors <= 1000:
            raise DEMSettingsError(f"dem.max_neighbors = {self.max_neighbors!r}: must be an "
                                   "integer in [4, 1000]")
        if self.max_overlap is not None:
            check_value(f"{f}.max_overlap", self.max_overlap, 0, 1, lo_open=True)
        check_value(f"{f}.v_moving", self.v_moving, 0, 1e3, lo_open=True, unit="m/s")
        if self.threads is not None and (not isinstance(self.threads, int) or self.threads < 1):
            raise DEMSettingsError(f"dem.threads = {self.threads!r}: must be a positive integer")
        if self.substeps is not None and (isinstance(self.substeps, bool)
                                          or not isinstance(self.substeps, int)
                                          or not 1 <= self.substeps <= 1000):
            raise DEMSettingsError(f"dem.substeps = {self.substeps!r}: must be None (as many "
                                   "as pay) or an integer in [1, 1000] (1: single rate)")
        if self.neighbor_lists not in K.LISTS_NAMES:
            raise DEMSettingsError(f"dem.neighbor_lists = {self.neighbor_lists!r}: must be one "
                                   f"of {', '.join(map(repr, K.LISTS_NAMES))}")

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


# -- the overlap guard --------------------------------------------------------------------
GUARD_CHAIN = 3.0     # the largest static contact force / the mean one at the bottom [-]
GUARD_CAP = 0.5       # no limit above half the contact diameter (a grain half through)
GUARD_RULE = ("per species pair and species-wall: the larger of (a) the static Hertz "
              "overlap under 3 x the mean bottom contact force of a hydrostatic column of "
              "the cell's height (phi rho g H d gap; / (2 cos 30 deg) per grain pair of a "
              "hexagonal packing, whole on a wall) and (b) the undamped Hertz overlap of a "
              "head-on impact at twice the free-fall speed from the top (2 sqrt(v0^2 + "
              "2 g H), v0 the insertion speed: a falling grain meets one rebounding from "
              "the bottom), capped at 0.5 of the contact diameter (R_i + R_j, "
              "wall: 2R); above it the run stops: a blow-up, not the physics of the scene")


def overlap_limits(scene: Scene, height: float | None = None, speed: float = 0.0) -> dict:
    """The default overlap guard of a scene (``DEMSettings.max_overlap = None``).

    For each species pair and each species with a wall the limit / contact diameter
    [-] is the larger of
      * the static Hertz overlap delta = (3 F / (4 Y* sqrt(R*)))^(2/3) under
        ``GUARD_CHAIN`` (3) times the mean contact force at the bottom of a
        hydrostatic column of height H (no Janssen screening: an upper bound):
        F_col = phi rho g H d gap per grain of the bottom row, carried by two
        contacts at 30 deg from the vertical in a hexagonal packing (F_col /
        (2 cos 30 deg) each) or by one on the bottom;
      * the undamped Hertz head-on impact overlap
        delta = (15 m* v^2 / (16 Y* sqrt(R*)))^(2/5) at v = 2 sqrt(speed^2 + 2 g H),
        a grain falling from the top meeting one that rebounds from the bottom (a
        pour's first batch: the hard pair at 5.4 m/s, 4.4 % of d);
    capped at ``GUARD_CAP`` (0.5): a grain half through its partner is a blow-up
    whatever the load. H = max(silo height, ``height``) [m] (the top of the fill or
    insertion region), ``speed`` [m/s] the largest speed a grain starts with.
    For the paper's materials and 80 cm cell: 0.5 (the cap) hyd-hyd, hyd-hf and
    hyd-wall (the settled 10,000-grain packing has up to 0.24-0.27), 0.064 hf-hf and
    0.074 hf-wall.

    Returns {"pair": (S, S) array, "wall": (S,) array, "rule": text, "height": H,
    "speed": v, "names": species names}."""
    sp = scene.species
    s = len(sp)
    H = max(scene.silo.height, height or 0.0)
    g = scene.silo.gravity
    v = 2.0 * math.sqrt(speed * speed + 2.0 * g * H)
    rho = max(A.density for A in sp)
    dmax = max(A.diameter for A in sp)
    f_col = scene.packing_fraction * rho * g * H * dmax * scene.silo.gap
    f_pair = GUARD_CHAIN * f_col / (2.0 * math.cos(math.pi / 6.0))
    f_wall = GUARD_CHAIN * f_col

    def limit(ys, rs, ms, f, diameter):
        static = (3.0 * f / (4.0 * ys * math.sqrt(rs))) ** (2.0 / 3.0)
        impact = (15.0 * ms * v * v / (16.0 * ys * math.sqrt(rs))) ** 0.4
        return min(GUARD_CAP, max(static, impact) / diameter)

    W = max(sp, key=lambda A: A.youngs_modulus)
    pair = np.zeros((s, s))
    wall = np.zeros(s)
    for a, A in enumerate(sp):
        for b, B in enumerate(sp):
            ys = effective_youngs(A.youngs_modulus, A.poisson_ratio, B.youngs_modulus,
                                  B.poisson_ratio)
            rs = A.radius * B.radius / (A.radius + B.radius)
            ms = A.mass * B.mass / (A.mass + B.mass)
            pair[a, b] = limit(ys, rs, ms, f_pair, A.radius + B.radius)
        ys = effective_youngs(A.youngs_modulus, A.poisson_ratio, W.youngs_modulus,
                              W.poisson_ratio)
        wall[a] = limit(ys, A.radius, A.mass, f_wall, A.diameter)
    return {"pair": pair, "wall": wall, "rule": GUARD_RULE, "height": H, "speed": v,
            "names": [A.name for A in sp]}


def guard_text(limits: dict) -> dict:
    """The guard of :func:`overlap_limits` for a record's meta: the rule, H [m], the
    impact speed [m/s] and the limit / contact diameter by pair ("hyd-hf") and wall."""
    n = limits["names"]
    out = {"rule": limits["rule"], "height": float(limits["height"]),
           "impact_speed": float(limits["speed"])}
    out["limits"] = {f"{n[a]}-{n[b]}": float(limits["pair"][a, b])
                     for a in range(len(n)) for b in range(a, len(n))}
    out["limits"].update({f"{n[a]}-wall": float(limits["wall"][a]) for a in range(len(n))})
    return out


def relax_tables(scene: Scene, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """The relaxing contact's constants by species code (contact.relaxed_normal):
    (pair (S, S, 4), wall (S, 4)), each row (g_n, g_t, exp(-dt/tau), 1/tau) with
    g = 1 - the relaxed fraction [-], dt the step [s] the slow contacts advance by and
    tau [s]. A contact relaxes with the parameters of its soft grain (only the soft
    species may relax: Scene); hyd-hf and hyd-wall relax their whole Y*, which the
    hydrogel's compliance dominates (the paper's materials: 99.8 % of 1/Y*). Zeros
    (elastic) for the other contacts."""
    sp = scene.species
    s = len(sp)
    pair = np.zeros((s, s, 4))
    wall = np.zeros((s, 4))
    for a, A in enumerate(sp):
        if not A.relaxes:
            continue
        row = (1.0 - A.relaxed_fraction, 1.0 - A.shear_fraction,
               math.exp(-dt / A.relax_time), 1.0 / A.relax_time)
        wall[a] = row
        for b in range(s):
            pair[a, b] = row
            pair[b, a] = row
    return pair, wall


def materials_from_scene(scene: Scene, limits: dict | None = None,
                         dt: float = math.inf) -> K.Materials:
    """Pair and wall constants by species code (0 soft, 1 hard).

    A wall has the Young's modulus and Poisson ratio of the stiffest species (the
    container is far stiffer than a hydrogel; the LIGGGHTS deck does the same), and
    R = m = inf; its friction is ``walls[name].friction`` for the plates and side
    walls and ``bottom_friction`` for the bottom and the orifice edges. ``limits``: the
    overlap guard ({"pair": (S, S), "wall": (S,)} / contact diameter, as
    :func:`overlap_limits` returns it; None: overlap_limits(scene)). dt: the step [s]
    of the slow contacts, for the relaxing law's per-step decay (:func:`relax_tables`;
    inf: none precomputed, the kernels then take exp(-h/tau) of each step h)."""
    sp = scene.species
    s = len(sp)
    py = np.zeros((s, s))
    pg = np.zeros((s, s))
    pb = np.zeros((s, s))
    pm = np.zeros((s, s))
    for a in range(s):
        for b in range(s):
            A, B = sp[a], sp[b]
            py[a, b] = effective_youngs(A.youngs_modulus, A.poisson_ratio, B.youngs_modulus,
                                        B.poisson_ratio)
            pg[a, b] = effective_shear(A.youngs_modulus, A.poisson_ratio, B.youngs_modulus,
                                       B.poisson_ratio)
            pp = scene.pair(A.name, B.name)
            pb[a, b] = damping_beta(pp.restitution)
            pm[a, b] = pp.friction
    # the container (glass plates, aluminium) is far stiffer than a hydrogel: walls take
    # the elastic constants of the stiffest species, as in the LIGGGHTS deck
    W = max(sp, key=lambda A: A.youngs_modulus)
    wy = np.array([effective_youngs(A.youngs_modulus, A.poisson_ratio, W.youngs_modulus,
                                    W.poisson_ratio) for A in sp])
    wg = np.array([effective_shear(A.youngs_modulus, A.poisson_ratio, W.youngs_modulus,
                                   W.poisson_ratio) for A in sp])
    wb = np.array([damping_beta(scene.walls[A.name].restitution) for A in sp])
    wm = np.array([scene.walls[A.name].friction for A in sp])
    wmb = np.array([scene.walls[A.name].bottom_friction for A in sp])
    # delta-free Hertz factors of each species pair and each species with a wall
    pk = np.zeros((4, s, s))
    pa = np.zeros((s, s))
    wk = np.zeros((4, s))
    for a in range(s):
        A = sp[a]
        for b in range(s):
            B = sp[b]
            rs = A.radius * B.radius / (A.radius + B.radius)
            ms = A.mass * B.mass / (A.mass + B.mass)
            pk[:, a, b] = hertz_prefactors(py[a, b], pg[a, b], rs, ms, pb[a, b])
            pa[a, b] = A.radius / (A.radius + B.radius)
        wk[:, a] = hertz_prefactors(wy[a], wg[a], A.radius, A.mass, wb[a])
    tab = np.zeros((s, s, 8))          # kn0, kt0, gn0, gt0, mu, ap, aq, 0
    tab[:, :, :4] = np.moveaxis(pk, 0, -1)
    tab[:, :, 4] = pm
    tab[:, :, 5] = pa
    tab[:, :, 6] = pa.T
    if limits is None:
        limits = overlap_limits(scene)
    tab[:, :, 7] = limits["pair"]
    p_vis, w_vis = relax_tables(scene, dt)
    return K.Materials(py, pg, pb, pm, wy, wg, wb, wm, wmb, tab, *wk,
                       np.array(limits["wall"], np.float64), p_vis, w_vis)


def _limit(scene: Scene, settings: DEMSettings, species, stiff: bool) -> dict:
    """The stable step [s] of the contacts of the species codes present (None: both):
    every species pair and species-wall contact if ``stiff``, else only the slow ones
    (those a multirate step does not sub-step: all but hard-hard and hard-wall; the
    Rayleigh time of the hard species left out too)."""
    codes = range(len(scene.species)) if species is None else sorted(
        set(int(c) for c in species))
    hard = scene.species.index(scene.hard)
    sp = [(c, scene.species[c]) for c in codes]
    tr = min((rayleigh_time(A.radius, A.density, A.youngs_modulus, A.poisson_ratio)
              for c, A in sp if stiff or c != hard), default=math.inf)
    best = (math.inf, "")
    for k, (a, A) in enumerate(sp):
        for b, B in sp[k:]:
            if not stiff and a == hard and b == hard:
                continue
            ys = effective_youngs(A.youngs_modulus, A.poisson_ratio, B.youngs_modulus,
                                  B.poisson_ratio)
            rs = A.radius * B.radius / (A.radius + B.radius)
            ms = A.mass * B.mass / (A.mass + B.mass)
            tc = hertz_contact_time(ms, rs, ys, settings.impact_speed)
            best = min(best, (tc, f"{A.name}-{B.name}"))
        if not stiff and a == hard:
            continue
        ys = effective_youngs(A.youngs_modulus, A.poisson_ratio, A.youngs_modulus,
                              A.poisson_ratio)
        tc = hertz_contact_time(A.mass, A.radius, ys, settings.impact_speed)
        best = min(best, (tc, f"{A.name}-wall"))
    limit = min(settings.rayleigh_fraction * tr, best[0] / settings.collision_steps)
    return {"limit": limit, "rayleigh": tr, "contact_time": best[0], "stiffest": best[1]}


def time_step_limit(scene: Scene, settings: DEMSettings = DEMSettings(),
                    species=None) -> dict:
    """The stable time step of a scene [s] and where it comes from.

    limit = min(rayleigh_fraction * min_species dt_R, t_c_min / collision_steps),
    dt_R the LIGGGHTS Rayleigh time, t_c_min the elastic Hertz contact time of the
    stiffest contact (every species pair and every species with a wall) at
    ``impact_speed``. species: the species codes present (None: both); a fill
    without hard grains (x_hf = 0) is limited by the soft species only.
    Returns {"limit", "rayleigh", "contact_time", "stiffest"}."""
    return _limit(scene, settings, species, True)


def slow_step_limit(scene: Scene, settings: DEMSettings = DEMSettings(),
                    species=None) -> dict:
    """The stable step [s] of a multirate run's steps: as :func:`time_step_limit` over
    the contacts evaluated once per step (every contact but hard-hard and hard-wall,
    which are sub-stepped) and the Rayleigh time of the soft species. The paper's
    materials: 9.71e-5 s (hyd-hf, contact time 1.94 ms at 1 m/s / 20) against
    1.09e-5 s for the hard contacts. Same keys as time_step_limit."""
    return _limit(scene, settings, species, False)


def resolve_dt(scene: Scene, settings: DEMSettings, species=None) -> float:
    """The time step of the stiffest contacts to use [s] (the sub-step of a multirate
    run); refuses a requested dt above the stable limit (of the species codes present,
    None: both)."""
    lim = time_step_limit(scene, settings, species)
    if settings.dt is None:
        return settings.dt_safety * lim["limit"]
    if settings.dt > lim["limit"] * (1 + 1e-12):
        raise DEMSettingsError(
            f"dem.dt = {settings.dt!r}: must be in (0, {lim['limit']:.6g}] [s] (stable limit: "
            f"min({settings.rayleigh_fraction:g} x Rayleigh time {lim['rayleigh']:.4g} s, "
            f"Hertz contact time {lim['contact_time']:.4g} s of {lim['stiffest']} at "
            f"{settings.impact_speed:g} m/s / {settings.collision_steps:g}))")
    return float(settings.dt)


def resolve_steps(scene: Scene, settings: DEMSettings, species=None) -> tuple[float, int]:
    """(step [s], sub-steps) of a run: the step is sub-steps x :func:`resolve_dt`.
    settings.substeps None: floor(dt_safety x slow limit / dt) when both species are
    present and that is >= 2, else 1; an explicit k >= 2 is refused (one line, with the limit)
    when k dt exceeds :func:`slow_step_limit` or a species is missing."""
    dt = resolve_dt(scene, settings, species)
    codes = (set(range(len(scene.species))) if species is None
             else set(int(c) for c in species))
    k = settings.substeps
    if k == 1:
        return dt, 1
    both = len(codes) >= 2
    slow = slow_step_limit(scene, settings, species)
    if k is None:
        target = settings.dt_safety * slow["limit"]
        n = int(math.floor(target / dt * (1 + 1e-12))) if both else 1
        return (dt * n, n) if n >= 2 else (dt, 1)
    if not both:
        raise DEMSettingsError(f"dem.substeps = {k}: a scene of one species has no slow "
                               "contacts to step over; use 1 or None")
    if k * dt > slow["limit"] * (1 + 1e-12):
        raise DEMSettingsError(
            f"dem.substeps = {k}: the step {k} x {dt:.4g} s = {k * dt:.4g} s is above the "
            f"slow contacts' stable limit {slow['limit']:.6g} s (Hertz contact time "
            f"{slow['contact_time']:.4g} s of {slow['stiffest']} / "
            f"{settings.collision_steps:g}); at most {int(slow['limit'] / dt)} sub-steps")
    return dt * k, k


def stored_normal_energy(kn0, delta, g, rmem):
    """Stored energy [J] of normal springs (arrays broadcast): kn0 = 4/3 Y* sqrt(R*)
    [N/m^1.5], overlap delta [m] (<= 0: none), g = 1 - the relaxed fraction [-] and the
    relaxed force R [N] of the relaxing law (contact module). Elastic (g = 0): Hertz's
    2/5 kn0 delta^(5/2). Relaxing: the relaxed arm's (1 - g) 2/5 kn0 delta^(5/2) plus the
    Maxwell arm's, a Hertz-like spring g kn0 (s - s_d) in s = delta^(3/2) about its
    dashpot's s_d = R / (g kn0): g kn0 [2/5 (delta^(5/2) - d_d^(5/2)) - s_d (delta - d_d)],
    d_d = s_d^(2/3), >= 0 and falling as the dashpot moves (the law dissipates)."""
    delta = np.maximum(np.asarray(delta, float), 0.0)
    g = np.asarray(g, float) + np.zeros_like(delta)
    e = 0.4 * kn0 * (1.0 - g) * delta ** 2.5
    with np.errstate(divide="ignore", invalid="ignore"):
        sd = np.where(g > 0, np.asarray(rmem, float) / (g * kn0), 0.0)
    dd = np.maximum(sd, 0.0) ** (2.0 / 3.0)
    em = g * kn0 * (0.4 * (delta ** 2.5 - dd ** 2.5) - sd * (delta - dd))
    return e + np.where((g > 0) & (delta > 0), em, 0.0)


class System:
    """Grains in the quasi-2D cell of a scene, with the kernels to advance them.

    scene: geometry (width, gap, orifice, gravity) and materials.
    pos: (N, 3) centres [m]; species: (N,) codes 0 (soft) / 1 (hard);
    vel, omega: (N, 3) [m/s], [rad/s] (default 0).
    closed: orifice closed (bottom is a full plane) if True.
    gravity: overrides scene.silo.gravity [m/s^2] (0 allowed, for collision tests).
    y_exit: grains whose centre falls below it leave [m] (default -d).
    top: upper end of the cell grid [m] (default: silo height); grains above share
        the top row of cells (still correct, only slower).
    alive: (N,) mask of the grains in the cell (default all); the others wait outside
        (the pour inserts them later: set P.alive and call :meth:`refresh`).
    insert_speed: the largest speed a grain is given from outside [m/s] (the pour's);
        with the top it sets the impact bound of the default overlap guard.
    The overlap guard in use: ``self.guard`` ({"pair", "wall"} / contact diameter;
    :func:`overlap_limits` unless settings.max_overlap is a number).
    """

    def __init__(self, scene: Scene, pos, species, vel=None, omega=None, *,
                 settings: DEMSettings = DEMSettings(), closed: bool = True,
                 gravity: float | None = None, y_exit: float | None = None,
                 top: float | None = None, bar_length: float = 0.04, alive=None,
                 insert_speed: float = 0.0):
        self.scene = scene
        self.settings = settings
        pos = np.array(pos, dtype=np.float64, ndmin=2)
        n = pos.shape[0]
        if pos.shape != (n, 3) or n < 1:
            raise DEMSettingsError(f"pos: shape {pos.shape}, must be (N, 3) with N >= 1")
        spc = np.asarray(species, dtype=np.int64).reshape(-1)
        if spc.shape != (n,) or spc.min() < 0 or spc.max() > 1:
            raise DEMSettingsError("species: must be N codes in {0 (soft), 1 (hard)}")
        vel = np.zeros((n, 3)) if vel is None else np.array(vel, np.float64).reshape(n, 3)
        omg = np.zeros((n, 3)) if omega is None else np.array(omega, np.float64).reshape(n, 3)
        if not (np.isfinite(pos).all() and np.isfinite(vel).all() and np.isfinite(omg).all()):
            raise DEMSettingsError("pos/vel/omega: must be finite")
        sp = scene.species
        rad = np.array([sp[c].radius for c in spc])
        mass = np.array([sp[c].mass for c in spc])
        self.dt, self.substeps = resolve_steps(scene, settings, np.unique(spc))
        S = len(scene.species)
        if settings.max_overlap is None:
            self.guard = overlap_limits(scene, top, insert_speed)
        else:
            self.guard = {"pair": np.full((S, S), float(settings.max_overlap)),
                          "wall": np.full(S, float(settings.max_overlap))}
        guard_max = float(max(self.guard["pair"].max(), self.guard["wall"].max()))
        d = float(np.mean([s.diameter for s in sp]))
        self.d = d
        skin = settings.skin if settings.skin is not None else 0.2 * d
        silo = scene.silo
        g = silo.gravity if gravity is None else check_value("gravity", gravity, 0, 1000,
                                                         unit="m/s^2")
        cell = 2.0 * rad.max() + skin
        y0 = -2.0 * d
        ytop = silo.height if top is None else top
        nx = max(1, int(silo.width // cell))
        ny = max(1, int((ytop - y0) // cell))
        cell = max(cell, silo.width / nx)   # cells span the width exactly
        # adaptive lists: a fast grain's cutoff R_i + R_j + s_i + s_j is at most
        # 2 R_max + 2 margin_max, searched over that many cells each way
        margin_max = LIST_MARGIN_MAX * skin
        wide = max(1, math.ceil((2.0 * rad.max() + 2.0 * margin_max) / cell))
        xc = 0.5 * silo.width
        self.config = K.Config(
            width=silo.width, gap=silo.gap, xl=xc - 0.5 * silo.orifice,
            xr=xc + 0.5 * silo.orifice, gravity=float(g), dt=self.dt, skin=float(skin),
            cell=float(cell), nx=nx, ny=ny, y0=y0, closed=int(bool(closed)),
            y_exit=float(-d if y_exit is None else y_exit),
            max_overlap=guard_max, flush_rate=0.0, flush_speed=0.0, flush_radius=0.0,
            bar_half=0.5 * bar_length, v_moving=settings.v_moving, near_radius=5.0 * d,
            hard_code=1, drag=0.0, nsub=int(self.substeps),
            visco=int(any(A.relaxes for A in sp)),
            lists=K.LISTS_NAMES[settings.neighbor_lists], margin_steps=LIST_MARGIN_STEPS,
            margin_max=float(margin_max), wide=int(wide))
        m = settings.max_neighbors
        # contact memory: the spring, and the relaxing law's memory only where it is on
        hw = K.HIST_RELAX if self.config.visco else K.HIST_ELASTIC
        self.P = K.Particles(
            pos=pos.copy(), vel=vel.copy(), omg=omg.copy(), frc=np.zeros((n, 3)),
            trq=np.zeros((n, 3)), rad=rad, mass=mass, inertia=0.4 * mass * rad ** 2, spc=spc,
            alive=(np.ones(n, np.int64) if alive is None
                   else np.asarray(alive, bool).astype(np.int64).reshape(n)), moved=np.zeros(n), fbot=np.zeros(n), fbar=np.zeros(n),
            err=np.zeros(n, np.int64), partner=np.full(n, -1, np.int64),
            whist=np.zeros((n, K.N_WALLS, hw)), wmask=np.zeros(n, np.int64),
            sfrc=np.zeros((n, 3)), strq=np.zeros((n, 3)), sfbot=np.zeros(n),
            sfbar=np.zeros(n), smean=np.zeros((n, 6)))
        cap = (n * m) // 2 + 1   # pairs: at most N M / 2
        self.NB = K.Neighbors(
            idx=np.zeros((n, m), np.int64), cnt=np.zeros(n, np.int64),
            nf=np.zeros(n, np.int64), off=np.zeros(n + 1, np.int64),
            pj=np.zeros(cap, np.int64), hist=np.zeros((cap, hw)),
            roff=np.zeros(n + 1, np.int64), rl=np.zeros(cap, np.int64),
            pf=np.zeros((cap, 8)), flag=np.zeros(n, np.int64),
            off_old=np.zeros(n + 1, np.int64), pj_old=np.zeros(cap, np.int64),
            hist_old=np.zeros((cap, hw)), xref=np.zeros((n, 3)),
            head=np.zeros(nx * ny, np.int64), nxt=np.zeros(n, np.int64),
            hoff=np.zeros(n + 1, np.int64), hs=np.zeros(cap, np.int64),
            hroff=np.zeros(n + 1, np.int64), hrs=np.zeros(cap, np.int64),
            margin2=np.full(n, 0.25 * skin * skin))
        self.M = materials_from_scene(scene, self.guard, self.dt)
        self._t_mark = 0.0     # the clock: time at the last mark [s] ...
        self._k_mark = 0       # ... and steps since it (t = t_mark + k dt)
        self.E = K.Exits(np.zeros(n), np.zeros(n, np.int64), np.zeros(n, np.int64),
                         np.zeros(n))
        self.counters = np.zeros(K.N_COUNTERS, np.int64)
        self.acc = np.zeros(K.N_ACC)
        self._check_inside()
        self.refresh()

    @property
    def neighbor_lists(self) -> str:
        """The neighbour lists this run builds (DEMSettings.neighbor_lists; a restored
        checkpoint's own)."""
        return {v: k for k, v in K.LISTS_NAMES.items()}[self.config.lists]

    # -- exits (views of self.E) ------------------------------------------------------
    @property
    def ex_t(self) -> np.ndarray:
        """Times the grains left, in order [s] (the first n_exits are set)."""
        return self.E.t

    @property
    def ex_id(self) -> np.ndarray:
        """Grains that left, in order."""
        return self.E.id

    @property
    def ex_near(self) -> np.ndarray:
        """Hard grains near the orifice as each grain left."""
        return self.E.near

    @property
    def ex_vy(self) -> np.ndarray:
        """Vertical velocity of each grain as it fell below y_exit [m/s] (< 0 down)."""
        return self.E.vy

    # -- the clock --------------------------------------------------------------------
    @property
    def t(self) -> float:
        """Simulated time [s]: the time of the last mark plus the steps since it times
        dt (a mark is set after every :meth:`step` unless ``mark=False``)."""
        return self._t_mark + self._k_mark * self.dt if self._k_mark else self._t_mark

    @t.setter
    def t(self, value: float) -> None:
        self._t_mark = float(value)
        self._k_mark = 0

    @property
    def t_mark(self) -> float:
        """Time of the last mark of the clock [s] (see :meth:`step`)."""
        return self._t_mark

    # -- state changes ------------------------------------------------------------
    @property
    def n(self) -> int:
        return self.P.pos.shape[0]

    def _threads(self):
        if self.settings.threads is not None:
            if self.settings.threads > 1:
                K.prefer_openmp(self.settings.threads)
            numba.set_num_threads(min(self.settings.threads, numba.config.NUMBA_NUM_THREADS))

    def _check_inside(self):
        P, C = self.P, self.config
        a = P.alive == 1
        x, y, z = P.pos[:, 0], P.pos[:, 1], P.pos[:, 2]
        bad = a & ((x < 0) | (x > C.width) | (z < 0) | (z > C.gap)
                   | ((y <= 0) & ((C.closed == 1) | (x <= C.xl) | (x >= C.xr))))
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise DEMSettingsError(f"pos[{i}] = {P.pos[i].tolist()}: centre outside the cell")

    def refresh(self):
        """Rebuild the neighbour list and evaluate forces without advancing the
        springs (after any change made from Python)."""
        self._threads()
        self.P.err[:] = 0
        bad = K.build_neighbors(self.P, self.NB, self.config)
        if bad >= 0:
            self._raise(K.NEIGHBOR_OVERFLOW, bad, -1)
        K.compute_forces(self.P, self.NB, self.M, self.config, 0.0, self.t)
        self.counters[[K.C_STATUS, K.C_BAD, K.C_PARTNER]] = 0
        st = self.P.err.max()
        if st:
            i = int(np.flatnonzero(self.P.err)[0])
            self._raise(int(self.P.err[i]), i, int(self.P.partner[i]))

    def set_config(self, **changes):
        """Change scalars of the run (e.g. closed=0, flush_rate=...)."""
        self.config = self.config._replace(**changes)

    def remove(self, ids):
        """Take grains out of the silo (they are neither exits nor in the silo)."""
        ids = np.asarray(ids, np.int64)
        self.P.alive[ids] = 0
        self.P.vel[ids] = 0.0
        self.P.omg[ids] = 0.0
        self.refresh()

    # -- checkpoints ----------------------------------------------------------------
    def state(self) -> dict:
        """Everything that determines the future of the run, as arrays: grains,
        neighbour list with its contact history, exits, counters, clock and the
        run's scalars. :meth:`restore` puts it back bit for bit. The scratch arrays
        of the neighbour list (kernels.NB_SCRATCH) are left out. A state written
        before the half neighbour list (no NB_off) does not load."""
        out = {f"P_{k}": v.copy() for k, v in self.P._asdict().items()}
        out.update({f"NB_{k}": v.copy() for k, v in self.NB._asdict().items()
                    if k not in K.NB_SCRATCH})
        out.update(ex_t=self.ex_t.copy(), ex_id=self.ex_id.copy(), ex_near=self.ex_near.copy(),
                   ex_vy=self.ex_vy.copy(), counters=self.counters.copy(), acc=self.acc.copy(),
                   t=np.float64(self.t), t_mark=np.float64(self._t_mark),
                   k_mark=np.int64(self._k_mark),
                   config=np.array([float(v) for v in self.config], np.float64))
        return out

    def restore(self, st: dict) -> None:
        """Put back a :meth:`state` of a System built for the same scene and grains."""
        if "NB_off" not in st:
            raise DEMSettingsError("checkpoint: written by an older DEM (full neighbour "
                                   "list, no NB_off); it cannot be resumed by this version")
        for name, nt in (("P", self.P), ("NB", self.NB)):
            for k, v in nt._asdict().items():
                if name == "NB" and k in K.NB_SCRATCH:
                    continue
                if f"{name}_{k}" not in st and k in K.P_MULTIRATE:
                    v[...] = 0.0      # a state from before multirate: single rate (below)
                    continue
                if f"{name}_{k}" not in st and k == "margin2":
                    v[...] = 0.25 * self.config.skin * self.config.skin   # fixed lists
                    continue
                if f"{name}_{k}" not in st:
                    raise DEMSettingsError(f"checkpoint: no {name}.{k}; it was written by "
                                           "another version of the DEM and cannot be resumed")
                a = st[f"{name}_{k}"]
                if a.shape != v.shape:
                    raise DEMSettingsError(f"checkpoint: {name}.{k} has shape {a.shape}, the "
                                           f"run has {v.shape}")
                v[...] = a
        for k in ("ex_t", "ex_id", "ex_near", "counters", "acc"):
            getattr(self, k)[...] = st[k]
        # exit velocities came later: a state without them gives nan for its exits
        self.ex_vy[...] = st["ex_vy"] if "ex_vy" in st else np.nan
        if "t_mark" in st:
            self._t_mark = float(st["t_mark"])
            self._k_mark = int(st["k_mark"])
        else:
            self.t = float(st["t"])
        types = [type(v) for v in self.config]
        values = list(st["config"])
        # fields added at the end since, with what a state written before them ran:
        # nsub (single rate), visco (elastic), the neighbour lists (fixed; its margin
        # fields are not read then)
        late = [1, 0, K.LISTS_FIXED, self.config.margin_steps, self.config.margin_max,
                self.config.wide]
        values += late[len(values) - len(types) + len(late):] if len(values) < len(types) else []
        config = K.Config(*[tp(v) for tp, v in zip(types, values)])
        if config.visco != self.config.visco:
            raise DEMSettingsError("checkpoint: written with another contact law (elastic "
                                   "against relaxing); resume it with the scene it was made "
                                   "with")
        if config.nsub != self.config.nsub or config.dt != self.config.dt:
            raise DEMSettingsError(
                f"checkpoint: written with a step of {config.dt:.6g} s in {config.nsub} "
                f"sub-step(s), this run has {self.config.dt:.6g} s in {self.config.nsub} "
                "(dem.dt, dem.substeps); resume it with the settings it was made with")
        self.config = config
        K.hard_slots(self.P, self.NB, self.config)   # derived from the restored lists

    # -- running ------------------------------------------------------------------
    def _raise(self, status, i, partner):
        what = K.STATUS_TEXT.get(status, f"status {status}")
        P = self.P
        if partner >= 0:
            other = f"grain {partner}"
        elif partner <= -1 and status in (K.OVERLAP, K.ESCAPED):
            other = ("front plate", "back plate", "left wall", "right wall",
                     "bottom left of the orifice", "bottom right of the orifice")[-1 - partner]
        else:
            other = ""
        sp = self.scene.species[int(P.spc[i])].name
        if status == K.OVERLAP:
            c = int(P.spc[i])
            lim = (self.guard["pair"][c, int(P.spc[partner])] if partner >= 0
                   else self.guard["wall"][c])
            what += f" ({lim:.3g} of it, dem.max_overlap)"
        msg = (f"grain {i} ({sp}) at t = {self.t:.6g} s: {what}"
               + (f" (with {other})" if other else "")
               + f"; position {np.round(P.pos[i], 6).tolist()} m, velocity "
               f"{np.round(P.vel[i], 4).tolist()} m/s, dt = {self.dt:.4g} s")
        raise DEMError(msg, grain=i, partner=partner, t=self.t, status=status)

    def step(self, nsteps: int, mark: bool = True):
        """Advance nsteps time steps; raises DEMError on an unphysical state.

        The time of step k after the clock's last mark is t_mark + k dt [s]; ``mark``
        sets a new mark at the end. Advancing n1 steps with mark=False, then n2, gives
        the bits of one call of n1 + n2 steps, exit times and clock included."""
        nsteps = int(nsteps)
        if nsteps <= 0:
            return
        self._threads()
        self.counters[K.C_STATUS] = 0
        done = K.advance(self.P, self.NB, self.M, self.config, nsteps, self._t_mark,
                         self._k_mark, self.E, self.counters, self.acc)
        self._k_mark += done
        if mark:
            self.t = self.t
        st = int(self.counters[K.C_STATUS])
        if st != 0:
            self._raise(st, int(self.counters[K.C_BAD]), int(self.counters[K.C_PARTNER]))

    def run_for(self, duration: float):
        """Advance by duration [s] (rounded to whole steps, at least one if > 0)."""
        if duration > 0:
            self.step(max(1, int(round(duration / self.dt))))

    # -- measurements ---------------------------------------------------------------
    @property
    def alive(self) -> np.ndarray:
        return self.P.alive == 1

    @property
    def n_exits(self) -> int:
        return int(self.counters[K.C_EXITS])

    def kinetic_energy(self) -> float:
        """Translational + rotational kinetic energy of the grains in the silo [J]."""
        P, a = self.P, self.alive
        return float(0.5 * np.sum(P.mass[a] * np.sum(P.vel[a] ** 2, 1))
                     + 0.5 * np.sum(P.inertia[a] * np.sum(P.omg[a] ** 2, 1)))

    def potential_energy(self) -> float:
        """Gravitational energy m g y of the grains in the silo [J]."""
        P, a = self.P, self.alive
        return float(np.sum(P.mass[a] * self.config.gravity * P.pos[a, 1]))

    def wall_overlaps(self) -> np.ndarray:
        """(N, 6) overlap [m] of each grain with each wall (0 if none or gone):
        front, back, left, right, bottom left and bottom right of the orifice."""
        P, C = self.P, self.config
        x, y, z = P.pos[:, 0], P.pos[:, 1], P.pos[:, 2]
        R = P.rad
        out = np.zeros((self.n, 6))
        out[:, 0] = R - z
        out[:, 1] = R - (C.gap - z)
        out[:, 2] = R - x
        out[:, 3] = R - (C.width - x)
        if C.closed:
            out[:, 4] = R - y
        else:
            for w, ex in ((4, np.minimum(x, C.xl)), (5, np.maximum(x, C.xr))):
                out[:, w] = R - np.hypot(ex - x, np.minimum(y, 0.0) - y)
        out[~self.alive] = 0.0
        return np.clip(out, 0.0, None)

    def overlaps(self):
        """(overlap / contact diameter [-], height of the contact [m]) of every
        grain-grain contact (diameter R_i + R_j) and grain-wall contact (diameter 2 R)."""
        P = self.P
        pairs = self.contacts()
        ov, y = np.zeros(0), np.zeros(0)
        if len(pairs):
            i, j = pairs[:, 0], pairs[:, 1]
            rs = P.rad[i] + P.rad[j]
            ov = (rs - np.linalg.norm(P.pos[j] - P.pos[i], axis=1)) / rs
            y = 0.5 * (P.pos[i, 1] + P.pos[j, 1])
        w = self.wall_overlaps() / (2 * P.rad[:, None])
        g, k = np.nonzero(w > 0)
        return np.r_[ov, w[g, k]], np.r_[y, P.pos[g, 1]]

    def max_overlap(self) -> tuple[float, float]:
        """(largest overlap / contact diameter [-], its height [m]) over grain pairs and
        walls; (0, nan) without contacts."""
        ov, y = self.overlaps()
        if ov.size == 0:
            return 0.0, float("nan")
        k = int(np.argmax(ov))
        return float(ov[k]), float(y[k])

    def elastic_energy(self) -> float:
        """Stored energy of the normal springs of all contacts [J]: Hertz's
        8/15 Y* sqrt(R*) delta^(5/2) (:func:`stored_normal_energy` for a relaxing one)."""
        P, M = self.P, self.M
        pairs = self.contacts()
        e = 0.0
        relax = self.config.visco != 0
        if len(pairs):
            i, j = pairs[:, 0], pairs[:, 1]
            d = np.linalg.norm(P.pos[j] - P.pos[i], axis=1)
            delta = P.rad[i] + P.rad[j] - d
            rs = P.rad[i] * P.rad[j] / (P.rad[i] + P.rad[j])
            ys = M.p_ystar[P.spc[i], P.spc[j]]
            g = M.p_vis[P.spc[i], P.spc[j], 0] if relax else 0.0
            mem = self._pair_memory(pairs) if relax else 0.0
            e += float(np.sum(stored_normal_energy(4.0 / 3.0 * ys * np.sqrt(rs), delta, g,
                                                   mem)))
        dw = self.wall_overlaps()
        ys = M.w_ystar[P.spc][:, None]
        g = M.w_vis[P.spc, 0][:, None] if relax else 0.0
        mem = np.where(dw > 0, P.whist[:, :, 3], 0.0) if relax else 0.0
        e += float(np.sum(stored_normal_energy(4.0 / 3.0 * ys * np.sqrt(P.rad)[:, None], dw,
                                               g, mem)))
        return e

    def _pair_memory(self, pairs) -> np.ndarray:
        """The relaxed normal force R [N] stored for each pair (i < j) of ``pairs``."""
        NB = self.NB
        out = np.zeros(len(pairs))
        for q, (i, j) in enumerate(pairs):
            k = NB.off[i] + int(np.flatnonzero(NB.pj[NB.off[i]:NB.off[i + 1]] == j)[0])
            out[q] = NB.hist[k, 3]
        return out

    def contacts(self) -> np.ndarray:
        """(n, 2) int64 grain pairs i < j in contact now."""
        return K.contact_forces(self.P, self.NB, self.M)[0]
