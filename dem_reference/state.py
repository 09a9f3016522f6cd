"""The DEM's state as NamedTuples of arrays and scalars (:class:`Particles`,
:class:`Neighbors`, :class:`Exits`, :class:`Materials`, :class:`Config`) and the codes
the kernels write (status, counters, accumulators, flags). Plain definitions: the
kernels (:mod:`dem_reference.kernels`, :mod:`dem_reference.neighbors`) read them and
:mod:`dem_reference.kernels` re-exports every name. SI units: [m], [s], [kg], [N].
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

# status codes of a run (counters[C_STATUS])
OK, OVERLAP, ESCAPED, NOT_FINITE, NEIGHBOR_OVERFLOW = 0, 1, 2, 3, 4
STATUS_TEXT = {OVERLAP: "overlap above the allowed fraction of the diameter",
               ESCAPED: "escaped through a wall",
               NOT_FINITE: "position or velocity not finite",
               NEIGHBOR_OVERFLOW: "more neighbours than max_neighbors"}
# counters layout
C_STATUS, C_BAD, C_EXITS, C_REBUILDS, C_STEPS, C_PARTNER = 0, 1, 2, 3, 4, 5
N_COUNTERS = 6
# accumulators layout: impulses [N s] on the bar and on the whole bottom, max overlap / d
A_BAR, A_BOTTOM, A_MAXOVL = 0, 1, 2
N_ACC = 3
N_WALLS = 6   # front, back, left, right, bottom-left block, bottom-right block
SIDE_BITS = 0b111100   # wmask bits of the walls 2 .. 5 (all but the plates)


class Particles(NamedTuple):
    """Structure-of-arrays state of N grains (SI units)."""
    pos: np.ndarray      # (N, 3) centre [m]
    vel: np.ndarray      # (N, 3) [m/s]
    omg: np.ndarray      # (N, 3) angular velocity [rad/s]
    frc: np.ndarray      # (N, 3) total force incl. gravity [N]
    trq: np.ndarray      # (N, 3) torque [N m]
    rad: np.ndarray      # (N,) radius [m]
    mass: np.ndarray     # (N,) [kg]
    inertia: np.ndarray  # (N,) moment of inertia 2/5 m R^2 [kg m^2]
    spc: np.ndarray      # (N,) int64 species code (0 soft, 1 hard)
    alive: np.ndarray    # (N,) int64: 1 in the silo, 0 gone
    moved: np.ndarray    # (N,) last time the speed exceeded Config.v_moving [s]
    fbot: np.ndarray     # (N,) y force of the bottom blocks on the grain [N]
    fbar: np.ndarray     # (N,) part of fbot with the contact point on the bar [N]
    err: np.ndarray      # (N,) int64 error code found in the force loop
    partner: np.ndarray  # (N,) int64 partner (grain id, or -1-wall) of that error
    whist: np.ndarray    # (N, 6, 3 or 7) contact memory with each wall (as Neighbors.hist)
    wmask: np.ndarray    # (N,) int64 bit w set: whist[:, w] may be nonzero
    # multirate runs (Config.nsub > 1) only: the stiff part of the force of a hard grain
    # (its contacts with hard grains and walls), evaluated every sub-step; frc, trq, fbot
    # and fbar then hold the rest (evaluated every step)
    sfrc: np.ndarray     # (N, 3) stiff force [N]
    strq: np.ndarray     # (N, 3) stiff torque [N m]
    sfbot: np.ndarray    # (N,) y force of the bottom blocks, stiff part [N]
    sfbar: np.ndarray    # (N,) part of sfbot on the bar [N]
    smean: np.ndarray    # (N, 6) scratch of a step: a hard grain's mean drift velocity
    #                      [m/s] and angular velocity [rad/s] over its sub-steps


class Neighbors(NamedTuple):
    """Verlet list with skin, and the pairs in compressed rows.

    idx/cnt: every partner of grain i, forward ones (j > i) first, then reverse
    ones (j < i). Each pair (i < j) is stored once, in the row of i: pair slots
    off[i] .. off[i+1]-1 hold the partner pj, the tangential spring hist and the
    force slot pf of a step; the reverse pairs of grain j are listed, in a fixed
    order, in rl[roff[j] .. roff[j+1]-1]. History is kept over rebuilds."""
    idx: np.ndarray       # (N, M) int64 partner ids: [0, nf) forward, [nf, cnt) reverse
    cnt: np.ndarray       # (N,) int64 all partners
    nf: np.ndarray        # (N,) int64 forward partners
    off: np.ndarray       # (N + 1,) int64 first pair slot of each grain
    pj: np.ndarray        # (cap,) int64 partner (the higher grain) of each pair slot
    hist: np.ndarray      # (cap, 3 or 7) contact memory of the lower grain against pj
    #                       (spring xi [m]; relaxing law: + R [N], zeta [m]; HIST_RELAX)
    roff: np.ndarray      # (N + 1,) int64 first entry of each grain in rl
    rl: np.ndarray        # (cap,) int64 pair slots where the grain is the higher one
    pf: np.ndarray        # (cap, 8) scratch of a step: force on the lower grain [N],
    #                       n x F_t [N], lever arms of the lower and the higher grain [m]
    flag: np.ndarray      # (N,) int64 scratch: what the drift found (F_* bits)
    off_old: np.ndarray   # scratch of a rebuild: the previous pairs
    pj_old: np.ndarray
    hist_old: np.ndarray
    xref: np.ndarray      # (N, 3) positions at the last build [m]
    head: np.ndarray      # (ncells,) int64 cell list heads (scratch)
    nxt: np.ndarray       # (N,) int64 cell list links (scratch)
    # multirate: the hard-hard pairs of each hard grain, in list order (derived from the
    # above at each build, neighbors.hard_slots): its forward slots hs[hoff[i]:hoff[i+1]]
    # and the slots of its reverse pairs hrs[hroff[i]:hroff[i+1]]
    hoff: np.ndarray      # (N + 1,) int64
    hs: np.ndarray        # (cap,) int64
    hroff: np.ndarray     # (N + 1,) int64
    hrs: np.ndarray       # (cap,) int64
    # each grain's margin s_i at the last build, squared [m^2]: the pair (i, j) is listed
    # when closer than R_i + R_j + s_i + s_j, and the list is rebuilt once a grain has
    # moved s_i (Config.lists; the fixed lists: s_i = skin / 2 for every grain)
    margin2: np.ndarray   # (N,)


# Particles fields of a multirate run (zero in a state written before it)
P_MULTIRATE = ("sfrc", "strq", "sfbot", "sfbar", "smean")
# Neighbors fields that a checkpoint need not keep (rebuilt before they are read)
NB_SCRATCH = ("pf", "flag", "off_old", "pj_old", "hist_old", "head", "nxt", "hoff", "hs",
              "hroff", "hrs")
# the neighbour lists (Config.lists, DEMSettings.neighbor_lists): one skin, partners in
# the cells' order (the DEM before 2026-12-25: kept so that its records are made again
# bit for bit); one skin, partners in index order; partners in index order and a margin
# per grain from its speed (the default). In index order a pair's place in the sums does
# not depend on when the list was built or how wide it is: the last two give the same
# bits (tests/test_dem_lists.py).
LISTS_FIXED, LISTS_INDEX, LISTS_ADAPTIVE = 0, 1, 2
LISTS_NAMES = {"fixed": LISTS_FIXED, "index": LISTS_INDEX, "adaptive": LISTS_ADAPTIVE}
# contact memory: the tangential spring xi [m] (columns 0-2 of NB.hist, P.whist) and, with
# the relaxing law (Config.visco = 1, HIST_RELAX columns), the relaxed normal force R [N]
# (column 3) and the relaxed spring zeta [m] (4-6); kept over rebuilds, forgotten when the
# contact opens
HIST_ELASTIC, HIST_RELAX = 3, 7
# per-grain flags of the drift
F_NOT_FINITE, F_EXIT, F_MOVED = 1, 2, 4


class Exits(NamedTuple):
    """Grains that left, in the order they left (filled up to counters[C_EXITS])."""
    t: np.ndarray         # (N,) time of leaving [s]
    id: np.ndarray        # (N,) int64 grain
    near: np.ndarray      # (N,) int64 hard grains within near_radius above the orifice then
    vy: np.ndarray        # (N,) vertical velocity as the centre fell below y_exit [m/s]


class Materials(NamedTuple):
    """Pair and wall constants, indexed by species code. kn0 .. gt0 are the
    delta-free factors of the Hertz law (contact.hertz_prefactors) of each species
    pair (p_tab, one row of 8 per pair, with the friction mu and the lever-arm
    fractions ap = R_a / (R_a + R_b), aq = R_b / (R_a + R_b)) and of each species
    with a wall (w_kn0 .. w_gt0). The overlap guard: p_tab[a, b, 7] the largest
    overlap / (R_a + R_b) of a pair, w_ovl[a] the largest overlap / 2 R_a of a grain on
    a wall (system.overlap_limits); above it the run stops (status OVERLAP)."""
    p_ystar: np.ndarray   # (S, S) [Pa]
    p_gstar: np.ndarray   # (S, S) [Pa]
    p_beta: np.ndarray    # (S, S) [-]
    p_mu: np.ndarray      # (S, S) [-]
    w_ystar: np.ndarray   # (S,) [Pa]
    w_gstar: np.ndarray   # (S,) [Pa]
    w_beta: np.ndarray    # (S,) [-]
    w_mu: np.ndarray      # (S,) plates and side walls [-]
    w_mub: np.ndarray     # (S,) bottom blocks and orifice edges [-]
    p_tab: np.ndarray     # (S, S, 8) kn0, kt0, gn0, gt0, mu, ap, aq, guard of a species pair
    w_kn0: np.ndarray     # (S,)
    w_kt0: np.ndarray
    w_gn0: np.ndarray
    w_gt0: np.ndarray
    w_ovl: np.ndarray     # (S,) overlap guard of a grain on a wall [-] (/ 2 R)
    p_vis: np.ndarray     # (S, S, 4) relaxing law of a pair: g_n, g_t, exp(-dt/tau), 1/tau
    w_vis: np.ndarray     # (S, 4) the same with a wall (all zeros: elastic; system.relax_tables)


class Config(NamedTuple):
    """Scalars of a run (SI units)."""
    width: float          # [m]
    gap: float            # [m]
    xl: float             # left orifice edge [m]
    xr: float             # right orifice edge [m]
    gravity: float        # [m/s^2]
    dt: float             # [s]
    skin: float           # [m]
    cell: float           # cell size [m]
    nx: int
    ny: int
    y0: float             # lower edge of the cell grid [m]
    closed: int           # 1: orifice closed (bottom is a full plane)
    y_exit: float         # grains below this height exit [m]
    max_overlap: float    # the largest overlap guard of the run [-] (information only: the
                          # kernels read each pair's in Materials; kept for the checkpoint layout)
    flush_rate: float     # air flush: drag rate towards the upward air speed [1/s] (0: off)
    flush_speed: float    # air flush: upward air speed [m/s]
    flush_radius: float   # radius around (xc, 0) pushed by the flush [m]
    bar_half: float       # half length of the pressure bar [m]
    v_moving: float       # speed above which a grain counts as moving [m/s]
    near_radius: float    # radius of the half circle for hard_near [m]
    hard_code: int        # species code of the hard species
    drag: float           # linear drag -m drag v on every grain [1/s] (filling only; 0: off)
    nsub: int             # sub-steps of dt / nsub for the stiff contacts (1: single rate)
    visco: int            # 1: some contacts relax (Materials.p_vis, w_vis; HIST_RELAX)
    # fields added since: what a checkpoint written before them gets (system.restore)
    lists: int            # LISTS_FIXED, LISTS_INDEX or LISTS_ADAPTIVE
    margin_steps: float   # adaptive lists: a grain's margin covers this many steps at
                          # its speed at the build [-] ...
    margin_max: float     # ... between skin / 2 and this [m]
    wide: int             # cells a grain with a margin above skin / 2 searches each way
