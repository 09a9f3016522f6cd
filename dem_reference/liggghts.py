"""The Scene as a LIGGGHTS 3.8 input deck (the paper's own DEM code).

:func:`write_deck` writes ``in.silo`` and ``bottom.stl`` (the bottom plate with its
centred slit) for any :class:`clogmodel.Scene`, so a user can rerun our scene in
LIGGGHTS: materials per species, walls, our pour (batches until every grain is in, or
an ERROR and a non-zero exit), settling with the orifice plugged, then discharge with
grains removed below the plate and the paper's clog check and flush. ``liggghts -in
in.silo -log log.liggghts`` runs it (``mpirun --allow-run-as-root -np 2 liggghts ...``
on two ranks); :func:`read_liggghts_run` reads the run (``exits.dump``,
``series.txt``, ``log.liggghts``) as a :class:`clogmodel.Record` (engine "liggghts").

Atom types: 1 = soft species, 2 = hard species, 3 = front/back plates and side walls,
4 = bottom plate, orifice edges and the plug. LIGGGHTS takes a wall's elastic
constants from its type; walls get the hard species' Young's modulus and Poisson
ratio. Wall friction and restitution per species come from ``scene.walls`` (type 3:
``friction``, type 4: ``bottom_friction``).
"""
from __future__ import annotations

import math
from pathlib import Path

from clogmodel import Scene

__all__ = ["write_deck", "liggghts_timestep_limit", "DeckSettings", "read_liggghts_run",
           "write_deck_scene", "read_deck_scene", "check_deck_scene", "DECK_SCENE"]

from dataclasses import dataclass


@dataclass(frozen=True)
class DeckSettings:
    """dt: timestep [s]; skin: neighbour skin [m]; settle_time: settling with the
    orifice plugged [s]; discharge_time: discharge after the plug is removed [s];
    thermo_every: steps between log lines; dump_every: steps between dumps (0: none)."""
    dt: float = 1e-5
    skin: float = 1e-3
    settle_time: float = 1.0
    discharge_time: float = 1.0
    thermo_every: int = 1000
    dump_every: int = 0


def _is_prime(n: int) -> bool:
    if n < 2:
        return False
    for p in range(2, int(math.isqrt(n)) + 1):
        if n % p == 0:
            return False
    return True


def _prime_seed(seed: int, k: int) -> int:
    """LIGGGHTS wants prime seeds > 10000: the k-th prime from a seed-dependent start."""
    n = 10007 + (seed * 7919 + k * 104729) % 10_000_000
    while not _is_prime(n):
        n += 1
    return n


def liggghts_timestep_limit(scene: Scene) -> float:
    """Rayleigh time of the stiffest species [s] (LIGGGHTS warns above 20-30 % of it):
    pi R sqrt(rho/G) / (0.1631 nu + 0.8766), G = Y / (2 (1 + nu))."""
    out = math.inf
    for s in scene.species:
        G = s.youngs_modulus / (2 * (1 + s.poisson_ratio))
        out = min(out, math.pi * s.radius * math.sqrt(s.density / G)
                  / (0.1631 * s.poisson_ratio + 0.8766))
    return out


def _bottom_stl(scene: Scene) -> str:
    W, gap, D = scene.silo.width, scene.silo.gap, scene.silo.orifice
    a, b = 0.5 * (W - D), 0.5 * (W + D)
    tris = []
    for x0, x1 in ((0.0, a), (b, W)):
        if x1 <= x0:
            continue
        p = [(x0, 0.0, 0.0), (x1, 0.0, 0.0), (x1, 0.0, gap), (x0, 0.0, gap)]
        tris += [(p[0], p[1], p[2]), (p[0], p[2], p[3])]
    lines = ["solid bottom"]
    for t in tris:
        lines.append("  facet normal 0 1 0\n    outer loop")
        lines += [f"      vertex {x:.9g} {y:.9g} {z:.9g}" for x, y, z in t]
        lines.append("    endloop\n  endfacet")
    lines.append("endsolid bottom")
    return "\n".join(lines) + "\n"


_PREAMBLE = """atom_style granular
atom_modify map array
boundary f f f
newton off
communicate single vel yes
units si
soft_particles yes
"""


def _physics(scene: Scene, settings: DeckSettings) -> str:
    """Materials by atom type, the pair style, gravity and the walls (types: 1 soft,
    2 hard, 3 plates and side walls, 4 bottom and orifice edges)."""
    soft, hard = scene.species
    s = scene.silo
    types = [soft, hard]
    Y = [soft.youngs_modulus, hard.youngs_modulus, hard.youngs_modulus, hard.youngs_modulus]
    nu = [soft.poisson_ratio, hard.poisson_ratio, hard.poisson_ratio, hard.poisson_ratio]

    def e(i, j):
        if i < 2 and j < 2:
            return scene.pair(types[i].name, types[j].name).restitution
        if i < 2 or j < 2:
            return scene.walls[types[min(i, j)].name].restitution
        return 0.5

    def mu(i, j):
        if i < 2 and j < 2:
            return scene.pair(types[i].name, types[j].name).friction
        if i < 2 or j < 2:
            w = scene.walls[types[min(i, j)].name]
            return w.friction if max(i, j) == 2 else w.bottom_friction
        return 0.0

    mat = lambda f: " ".join(f"{f(i, j):.6g}" for i in range(4) for j in range(4))  # noqa: E731
    return f"""neighbor {settings.skin:.9g} bin
neigh_modify delay 0
# types: 1 {soft.name}, 2 {hard.name}, 3 plates and side walls, 4 bottom, edges, plug
fix m1 all property/global youngsModulus peratomtype {' '.join(f'{v:.6g}' for v in Y)}
fix m2 all property/global poissonsRatio peratomtype {' '.join(f'{v:.6g}' for v in nu)}
fix m3 all property/global coefficientRestitution peratomtypepair 4 {mat(e)}
fix m4 all property/global coefficientFriction peratomtypepair 4 {mat(mu)}
pair_style gran model hertz tangential history
pair_coeff * *
timestep {settings.dt:.9g}
fix gravi all gravity {s.gravity:.9g} vector 0.0 -1.0 0.0
fix wfront all wall/gran model hertz tangential history primitive type 3 zplane 0.0
fix wback all wall/gran model hertz tangential history primitive type 3 zplane {s.gap:.9g}
fix wleft all wall/gran model hertz tangential history primitive type 3 xplane 0.0
fix wright all wall/gran model hertz tangential history primitive type 3 xplane {s.width:.9g}
fix bottom all mesh/surface file bottom.stl type 4
"""


# the closed bottom is the plane y = 0 alone (our DEM's closed orifice); the slit mesh
# becomes a wall only when the plug is removed, so no grain touches both at once
_PLUG = "fix plug all wall/gran model hertz tangential history primitive type 4 yplane 0.0\n"
_SLIT = ("fix wbottom all wall/gran model hertz tangential history mesh n_meshes 1 "
         "meshes bottom\n")


def _integrate(settings: DeckSettings) -> str:
    return f"""fix integr all nve/sphere
compute ke all ke
thermo_style custom step atoms c_ke cpu
thermo {settings.thermo_every}
thermo_modify lost ignore norm no
"""


def write_packing_deck(scene: Scene, pos, species, out_dir, steps: int,
                       settings: DeckSettings = DeckSettings(), vel=None,
                       closed: bool = False, dump_final: bool = False, omega=None) -> Path:
    """A deck that starts from a given packing (our DEM's, so both codes run the same
    grains) and runs ``steps`` steps with the orifice open (``closed``: plugged by the
    plane y = 0): ``in.packing``, ``packing.data`` and ``bottom.stl``. pos [m] (n, 3),
    species codes (n,), vel [m/s], omega [rad/s] (written exactly: 17 digits).
    ``dump_final``: the last step's grains go to ``final.dump`` (id type x y z vx vy vz
    radius, 17 digits)."""
    import numpy as np
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    (out / "bottom.stl").write_text(_bottom_stl(scene))
    s = scene.silo
    pos = np.asarray(pos, float)
    sp = np.asarray(species, int)
    top = max(s.height, float(pos[:, 1].max()) + scene.diameter)
    lines = ["LAMMPS data file: a packing from dem_reference", "",
             f"{len(pos)} atoms", "4 atom types", "",
             f"0 {s.width:.9g} xlo xhi", f"{-0.1:.9g} {top:.9g} ylo yhi",
             f"0 {s.gap:.9g} zlo zhi", "", "Atoms", ""]
    for i, (x, c) in enumerate(zip(pos, sp)):
        spc = scene.species[c]
        lines.append(f"{i + 1} {c + 1} {spc.diameter:.9g} {spc.density:.9g} "
                     f"{x[0]:.17g} {x[1]:.17g} {x[2]:.17g}")
    if vel is not None or omega is not None:
        v = np.zeros((len(pos), 3)) if vel is None else np.asarray(vel, float)
        w = np.zeros((len(pos), 3)) if omega is None else np.asarray(omega, float)
        lines += ["", "Velocities", ""]
        lines += [f"{i + 1} " + " ".join(f"{c:.17g}" for c in (*v[i], *w[i]))
                  for i in range(len(pos))]
    (out / "packing.data").write_text("\n".join(lines) + "\n")
    deck = (f"# LIGGGHTS 3.8 timing deck from a dem_reference packing: {len(pos)} grains\n"
            + _PREAMBLE + "read_data packing.data\n" + _physics(scene, settings)
            + (_PLUG if closed else _SLIT) + _integrate(settings)
            + (f"dump fin all custom {int(steps)} final.dump id type x y z vx vy vz radius\n"
               'dump_modify fin format "%d %d' + " %.17g" * 7 + '"\n'
               if dump_final else "")
            + f"run {int(steps)}\n")
    path = out / "in.packing"
    path.write_text(deck)
    return path


def _pour_band(scene: Scene, pour) -> tuple[float, float]:
    """The insertion band [y0, y1] [m]: our pour's band at the full fill's height (fixed:
    a LIGGGHTS region does not follow the bed), y0 = max(height, h_fill + follow)."""
    y0 = max(pour.height, scene.initial_fill_height + pour.follow)
    return y0, y0 + pour.depth


def _protocol_loop(scene: Scene, protocol, dt: float, every: int, steps: int) -> str:
    """The discharge in windows of ``protocol.check_interval`` (a multiple of the exit
    interval); a window without exits is a clog, cleared as our DEM does: the log gets
    "FLUSH t = ..." and the grains within ``flush_remove_radius`` of the orifice centre
    are deleted (LIGGGHTS' next "Deleted n atoms" line counts them; they are not exits),
    then for ``flush_duration`` the grains within ``flush_radius`` (None: 5 d) get the air
    drag m flush_rate (flush_speed - max(v_y, 0)) upwards while v_y < flush_speed (fix
    addforce on a region, re-evaluated every step). Ends at the first window or flush
    that ends at or after ``steps`` steps (flushes count as discharge time), or when the
    cell is empty."""
    s = scene.silo
    d = float(sum(x.diameter for x in scene.species) / len(scene.species))
    rf = protocol.flush_radius if protocol.flush_radius is not None else 5 * d
    win = max(1, int(round(protocol.check_interval / dt / every))) * every
    win = min(win, max(every, math.ceil(steps / every) * every))   # a short discharge
    fl = max(1, int(round(protocol.flush_duration / dt / every))) * every
    n_win = max(1, math.ceil(steps / win))
    cx = 0.5 * s.width
    exe = f'every {every} "delete_atoms region below compress no"'
    return f"""# the paper's clog check and flush (dem_reference.silo.Protocol): windows of {win * dt:.6g} s
region rem cylinder z {cx:.9g} 0 {protocol.flush_remove_radius:.9g} INF INF units box
region air cylinder z {cx:.9g} 0 {rf:.9g} INF INF units box
variable fair atom mass*{protocol.flush_rate:.9g}*({protocol.flush_speed:.9g}-vy*(vy>0))*(vy<{protocol.flush_speed:.9g})
variable stp equal step
variable win loop {n_win}
label window
variable nbefore equal ${{na}}
run {win} {exe}
if "${{na}} == 0" then "jump SELF discharged"
if "${{stp}} >= {steps}" then "jump SELF discharged"
if "${{na}} < ${{nbefore}}" then "jump SELF nextwindow"
print "FLUSH t = ${{t}}"
delete_atoms region rem compress no
print "FLUSH removed: ${{na}} grains left"
fix air all addforce 0.0 v_fair 0.0 region air
run {fl} {exe}
unfix air
if "${{stp}} >= {steps}" then "jump SELF discharged"
label nextwindow
next win
jump SELF window
label discharged
"""


def write_deck(scene: Scene, out_dir, seed: int = 0,
               settings: DeckSettings = DeckSettings(), pour=None,
               exit_every: float = 0.005, protocol=None) -> Path:
    """Write ``in.silo`` and ``bottom.stl`` for ``scene`` into ``out_dir``; returns the
    deck's path. SI units throughout; the timestep is refused above the Rayleigh limit.

    The fill is poured as our :class:`dem_reference.silo.Pour` (default ``Pour()``):
    ``fix insert/rate/region`` puts batches every ``pour.interval`` at ``pour.rate``
    per metre of width, overlap-free, moving down at ``pour.speed``, into the band
    y in [y0, y0 + depth], y0 = max(height, h_fill + follow) (fixed: the band does not
    follow the bed). The pour repeats batches until every grain is in; after the
    expected pour time plus ``pour.stall_batches`` batches more the deck stops with
    "ERROR: LIGGGHTS inserted only n of N grains" (and a non-zero exit status). Then
    it settles for ``settings.settle_time`` with the plug in.

    Discharge (t = 0 at the opening: ``reset_timestep 0``) writes, every ``exit_every`` [s]: ``exits.dump`` (the grains below
    y = -d, id type x y vy, just before they are deleted; its timestep is the exit
    step) and ``series.txt`` (t [s], grains in the cell, the vertical force on the
    bottom plate and orifice edges [N]); :func:`read_liggghts_run` reads them. The
    discharge runs the paper's clog check and flush as :class:`dem_reference.silo.Protocol`
    (default ``Protocol()``): see :func:`_protocol_loop`."""
    from clogmodel.scene import SceneError
    from .silo import Pour, Protocol
    if any(sp.relaxes for sp in scene.species):
        raise SceneError("LIGGGHTS 3.8 has no relaxing contact: write the deck of "
                         "scene.elastic() (species.hyd.relaxed_fraction = 1)")
    pour = Pour() if pour is None else pour
    protocol = Protocol() if protocol is None else protocol
    limit = liggghts_timestep_limit(scene)
    if settings.dt > limit:
        raise SceneError(f"dt = {settings.dt:g}: above the Rayleigh limit {limit:.3g} s of the "
                         "stiffest species")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    (out / "bottom.stl").write_text(_bottom_stl(scene))
    soft, hard = scene.species
    s = scene.silo
    d = max(soft.diameter, hard.diameter)
    N = int(scene.grains)
    y0, y1 = _pour_band(scene, pour)
    top = max(s.height, y1 + d)
    dt = settings.dt
    batch_steps = max(1, int(round(pour.interval / dt)))
    per_s = pour.rate * s.width                      # grains / s over the whole width
    n_batches = math.ceil(N / max(per_s * batch_steps * dt, 1e-300)) + pour.stall_batches
    settle = int(round(settings.settle_time / dt))
    discharge = int(round(settings.discharge_time / dt))
    every = max(1, int(round(exit_every / dt)))
    dump = (f"dump dmp all custom {settings.dump_every} dump.silo id type x y z vx vy vz "
            f"fx fy fz radius\n" if settings.dump_every else "")
    header = (f"# LIGGGHTS 3.8 deck written by dem_reference.liggghts for a clogmodel Scene\n"
              f"# silo {s.width:g} x {s.height:g} m, gap {s.gap:g} m, orifice {s.orifice:g} m;\n"
              f"# {N} grains, x_hf = {scene.x_hf:g}; seed {seed}. SI units.\n")
    box = (f"region domain block 0 {s.width:.9g} {-0.1:.9g} {top:.9g} 0 {s.gap:.9g} "
           f"units box\ncreate_box 4 domain\n")
    physics = _physics(scene, settings).replace(
        "fix bottom all mesh/surface file", "fix bottom all mesh/surface/stress file")
    deck = header + _PREAMBLE + box + physics + _PLUG + f"""fix pts1 all particletemplate/sphere {_prime_seed(seed, 1)} atom_type 1 density constant {soft.density:.9g} radius constant {soft.radius:.9g}
fix pts2 all particletemplate/sphere {_prime_seed(seed, 2)} atom_type 2 density constant {hard.density:.9g} radius constant {hard.radius:.9g}
fix pdd all particledistribution/discrete {_prime_seed(seed, 3)} 2 pts1 {1 - scene.x_hf:.9g} pts2 {scene.x_hf:.9g}
# pour (dem_reference.silo.Pour): batches every {pour.interval:g} s, {per_s:.6g} grains/s,
# at {pour.speed:g} m/s downwards, overlap-free, in the band y = {y0:.6g}..{y1:.6g} m
region band block 0 {s.width:.9g} {y0:.9g} {y1:.9g} 0 {s.gap:.9g} units box
fix ins all insert/rate/region seed {_prime_seed(seed, 4)} distributiontemplate pdd nparticles {N} particlerate {per_s:.9g} insert_every {batch_steps} overlapcheck yes all_in yes vel constant 0 {-pour.speed:.9g} 0 region band ntry_mc 10000
""" + _integrate(settings) + f"""{dump}variable na equal atoms
variable t equal step*{dt:.17g}
# repeat batches until all {N} grains are in (at most {n_batches} batches)
variable batch loop {n_batches}
label pour
run {batch_steps}
if "${{na}} >= {N}" then "jump SELF poured"
next batch
jump SELF pour
label poured
if "${{na}} < {N}" then 'print "ERROR: LIGGGHTS inserted only ${{na}} of {N} grains after {n_batches} batches"' "insertion_failed_stop"
print "POURED ${{na}} of {N} grains at t = ${{t}} s"
unfix ins
# settle with the orifice plugged
run {settle}
# discharge: remove the plug; grains below y = -d are written to exits.dump, then deleted
unfix plug
reset_timestep 0
""" + _SLIT + f"""region below block INF INF INF {-d:.9g} INF INF units box
variable fy equal f_bottom[2]
fix series all print {every} "${{t}} ${{na}} ${{fy}}" file series.txt screen no title "# t[s] atoms fy_bottom[N]"
dump exits all custom {every} exits.dump id type x y vy
dump_modify exits region below
""" + _protocol_loop(scene, protocol, dt, every, discharge) + f"""print "DISCHARGED: ${{na}} grains left at t = ${{t}} s"
"""
    path = out / "in.silo"
    path.write_text(deck)
    return path


def _deck_dt(deck_text: str) -> float:
    import re
    m = re.search(r"^timestep (\S+)", deck_text, re.M)
    if m is None:
        raise ValueError("in.silo: no timestep line")
    return float(m.group(1))


def _read_exits_dump(path):
    """(step, id, type, vy) rows of every frame of exits.dump, first sighting of each id.
    A missing file, or one cut short (a frame with fewer atom lines than its "NUMBER OF
    ATOMS", a short or unreadable line), raises ValueError naming the line."""
    import numpy as np
    p = Path(path)
    if not p.exists():
        raise ValueError(f"{p}: no such file (has LIGGGHTS run the deck? cd {p.parent} && "
                         "liggghts -in in.silo -log log.liggghts)")
    rows = []
    step = None
    n_atoms = None
    lines = p.read_text(errors="replace").splitlines()

    def bad(i, why):
        return ValueError(f"{p}: truncated or not a dump of the deck at line {i + 1} ({why})")
    i = 0
    while i < len(lines):
        line = lines[i]
        if line.startswith("ITEM: TIMESTEP") or line.startswith("ITEM: NUMBER OF ATOMS"):
            try:
                v = int(lines[i + 1])
            except (IndexError, ValueError):
                raise bad(i + 1, f"no number after {line!r}") from None
            if line.startswith("ITEM: TIMESTEP"):
                step, n_atoms = v, None
            else:
                n_atoms = v
            i += 2
            continue
        if line.startswith("ITEM: ATOMS"):
            cols = line.split()[2:]
            if step is None or n_atoms is None or not {"id", "type", "vy"} <= set(cols):
                raise bad(i, "an ATOMS frame without its timestep, atom count or the "
                          "columns id type vy")
            ci, ct, cv = cols.index("id"), cols.index("type"), cols.index("vy")
            for k in range(n_atoms):
                j = i + 1 + k
                v = lines[j].split() if j < len(lines) else []
                if len(v) != len(cols):
                    raise bad(j, f"frame of step {step}: {k} of {n_atoms} atom lines")
                try:
                    rows.append((step, int(v[ci]), int(v[ct]), float(v[cv])))
                except ValueError:
                    raise bad(j, f"not numbers: {lines[j]!r}") from None
            i += 1 + n_atoms
            continue
        i += 1
    a = np.array(rows, float).reshape(-1, 4)
    if len(a):
        a = a[np.lexsort((a[:, 1], a[:, 0]))]
        _, first = np.unique(a[:, 1], return_index=True)
        a = a[np.sort(first)]
    return a


def read_liggghts_run(run_dir, scene: Scene, stop_threshold: float | None = None):
    """A LIGGGHTS run of :func:`write_deck`'s deck as a :class:`clogmodel.Record`
    (engine "liggghts"): ``exits`` from ``exits.dump`` (t [s] after the opening, the
    dump step of the grain's first sighting below y = -d, so exit times are resolved
    to the deck's exit interval; grain id; species from the atom type; hard_near -1, not
    modelled; v_exit [m/s]), ``series`` from ``series.txt`` (grains_left from LIGGGHTS'
    atom count, fill_height = grains_left x Scene.height_per_grain, ``pressure`` the mean
    vertical stress on the bottom plate F_y / (W gap) [Pa], not the orifice bar of our DEM,
    and ``bottom_force`` [N]) and ``clogs`` from the stops between exits (and from the
    opening to the first exit, from the last exit to the end) of at least
    ``stop_threshold`` [s] (default clogmodel.clogs.STOP_THRESHOLD): "flushed" when the
    deck's clog check flushed inside the stop ("FLUSH t = ..." in ``log.liggghts``; the
    grains it deleted are ``meta["removed"]``, not exits), else "released" when an
    exit follows, "blocked" at the end; the completing species and the arch are unknown
    (NaN / empty; meta says so). ``meta["deleted_in_log"]``: the grains LIGGGHTS
    deleted below the orifice by its log (None without ``log.liggghts``)."""
    import re

    import numpy as np
    import pandas as pd

    from clogmodel import Record
    from clogmodel.clogs import STOP_THRESHOLD
    from clogmodel.record import make_clogs_frame
    from .arch import MAX_SITES
    thr = STOP_THRESHOLD if stop_threshold is None else float(stop_threshold)
    d = Path(run_dir)
    deck = (d / "in.silo").read_text()
    dt = _deck_dt(deck)
    m = re.search(r"seed (-?\d+)\. SI units", deck)
    seed = int(m.group(1)) if m else None
    names = [x.name for x in scene.species]
    try:
        ser = np.loadtxt(d / "series.txt", comments="#", ndmin=2)
    except ValueError as e:
        raise ValueError(f"{d}/series.txt: truncated or not the deck's series "
                         f"({' '.join(str(e).split())})") from None
    if ser.size == 0:
        raise ValueError(f"{d}/series.txt: empty (did the discharge run?)")
    if ser.shape[1] < 3:
        raise ValueError(f"{d}/series.txt: {ser.shape[1]} columns, not the deck's three "
                         "(t, atoms, fy_bottom)")
    t_ser, left, fy = ser[:, 0], ser[:, 1].astype(np.int64), ser[:, 2]
    area = scene.silo.width * scene.silo.gap
    series = pd.DataFrame({"t": t_ser, "grains_left": left,
                           "fill_height": left * scene.height_per_grain,
                           "pressure": -fy / area, "bottom_force": -fy})
    ex = _read_exits_dump(d / "exits.dump")
    t_ex = ex[:, 0] * dt
    exits = pd.DataFrame({
        "t": t_ex, "grain": ex[:, 1].astype(np.int64),
        "species": pd.Categorical.from_codes(ex[:, 2].astype(np.int8) - 1, names),
        "hard_near": np.full(len(ex), -1, np.int16), "v_exit": ex[:, 3]})
    t_end = float(t_ser[-1])
    edges = np.concatenate([[0.0], t_ex, [t_end]])
    gaps = np.diff(edges)
    k = np.flatnonzero(gaps >= thr)
    start, dur = edges[k], gaps[k]
    last = k == len(gaps) - 1
    ended = np.where(last & (left[-1] > 0), 2, 0).astype(np.int8)  # blocked / released
    ints = np.zeros((len(k), 10), np.int64)
    ints[:, 0] = k                                      # grains out before the stop
    ints[:, 1] = ended
    ints[:, 3] = -1                                     # completing species: unknown
    ints[:, 8] = -1
    fh = np.interp(start, t_ser, left * scene.height_per_grain)
    pr = np.interp(start, t_ser, -fy / area)
    clogs = make_clogs_frame(start, dur, ints, np.full((len(k), MAX_SITES), -1, np.int8),
                             fh, pr, names)
    log = d / "log.liggghts"
    deleted = None
    flushes, removed = [], 0
    if log.exists():
        deleted, after_flush = 0, False
        for line in log.read_text(errors="replace").splitlines():
            mf = re.match(r"FLUSH t = (\S+)", line)
            if mf:
                flushes.append(float(mf.group(1)))
                after_flush = True
                continue
            md = re.match(r"Deleted (\d+) atoms", line)
            if md:
                if after_flush:
                    removed += int(md.group(1))
                    after_flush = False
                else:
                    deleted += int(md.group(1))
    fl = np.asarray(flushes)
    flushed = np.array([bool(((fl > a) & (fl <= a + b + 1e-9)).any())
                        for a, b in zip(start, dur)], bool)
    clogs["ended"] = pd.Categorical.from_codes(
        np.where(flushed, 1, np.where(last & (left[-1] > 0), 2, 0)).astype(np.int8),
        list(clogs["ended"].cat.categories))
    meta = {"engine": "liggghts", "version": "LIGGGHTS 3.8", "seed": seed,
            "scene": scene.to_dict(),
            "params": {"analysis": {"stop_threshold": thr}, "dem": {"dt": dt}},
            "n_grains": int(scene.grains), "n_out": int(len(exits)), "n_arches": int(len(clogs)),
            "t_end": t_end, "end_reason": "empty" if left[-1] == 0 else "time_limit",
            "grains_left": int(scene.grains - len(exits) - removed),
            "deleted_in_log": deleted, "removed": int(removed), "flushes": flushes,
            "exit_time_resolution": float(np.min(np.diff(t_ser))) if len(t_ser) > 1 else None,
            "completing": "unknown: the LIGGGHTS deck does not find arches (NaN)",
            "pressure": "mean vertical stress on the bottom plate F_y / (width gap) [Pa] "
                        "from fix mesh/surface/stress, not our DEM's orifice bar",
            # the calibration's flag: this series' pressure is not the orifice pressure
            # (not fitted by clog calibrate, not compared by clog validate's P(h))
            "pressure_measured": False, "species_known": True,
            "clogs_from": "stops between exits (from the opening, to the end) >= "
                          "stop_threshold; 'flushed' when a FLUSH of the deck's clog check "
                          "fell inside the stop; arches are not found (arch empty)"}
    return Record(exits, clogs, series, meta)


# -- the deck's own scene (written by `clog dem export-liggghts`) -----------------------

DECK_SCENE = "scene.toml"


def _toml_value(v) -> str:
    import json
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)                  # the shortest text that reads back exactly
    if isinstance(v, str):
        return json.dumps(v)            # a TOML basic string
    raise TypeError(f"cannot write {type(v).__name__} {v!r} to a scene file")


def _toml_key(k: str) -> str:
    import json
    import re
    return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else json.dumps(k)


def _toml_tables(d: dict, prefix: str = "") -> list[str]:
    plain = [f"{_toml_key(k)} = {_toml_value(v)}" for k, v in d.items()
             if not isinstance(v, dict)]
    out = ([f"[{prefix}]"] + plain + [""]) if prefix and plain else []
    for k, v in d.items():
        if isinstance(v, dict):
            out += _toml_tables(v, f"{prefix}.{_toml_key(k)}" if prefix else _toml_key(k))
    return out


def write_deck_scene(scene: Scene, out_dir, stop_threshold: float | None = None) -> Path:
    """Write ``out_dir/scene.toml``: the scene a deck was made from (and the record's
    ``analysis.stop_threshold`` [s]), as a scene file that
    :func:`clogmodel.scenefile.load_scene_file` reads back to the same Scene (checked
    here: a scene that would not read back exactly is refused). It makes a deck
    self-describing: ``clog dem import-liggghts`` reads it, and ``clog dem run
    DECK/scene.toml`` runs the same scene in our DEM."""
    import tomllib

    from clogmodel.scene import SceneError
    from clogmodel.scenefile import build
    d = scene.to_dict()
    if stop_threshold is not None:
        d["analysis"] = {"stop_threshold": float(stop_threshold)}
    text = ("# the scene of this LIGGGHTS deck (written by clog dem export-liggghts;\n"
            "# read by clog dem import-liggghts). SI units.\n"
            + "\n".join(_toml_tables(d)))
    back, params = build(tomllib.loads(text))
    if back.to_dict() != scene.to_dict() or (
            stop_threshold is not None
            and params.analysis.stop_threshold != float(stop_threshold)):
        raise SceneError(f"{DECK_SCENE}: the scene does not read back exactly (a bug)")
    path = Path(out_dir) / DECK_SCENE
    path.write_text(text)
    return path


def _deck_header(deck_text: str) -> dict:
    """The scene numbers of write_deck's header (%g, as written); {} when absent."""
    import re
    m = re.search(r"^# silo (\S+) x (\S+) m, gap (\S+) m, orifice (\S+) m;\n"
                  r"# (\d+) grains, x_hf = (\S+); seed", deck_text, re.M)
    if m is None:
        return {}
    keys = ("silo.width", "silo.height", "silo.gap", "silo.orifice", "fill.grains",
            "mixture.x_hf")
    return dict(zip(keys, m.groups()))


def check_deck_scene(scene: Scene, deck_text: str, where: str = "in.silo") -> None:
    """Refuse (SceneError, one line) a scene that is not the one of a deck's header:
    width, height, gap, orifice, grains and x_hf as write_deck wrote them."""
    from clogmodel.scene import SceneError
    mine = {"silo.width": f"{scene.silo.width:g}", "silo.height": f"{scene.silo.height:g}",
            "silo.gap": f"{scene.silo.gap:g}", "silo.orifice": f"{scene.silo.orifice:g}",
            "fill.grains": f"{int(scene.grains)}", "mixture.x_hf": f"{scene.x_hf:g}"}
    for k, v in _deck_header(deck_text).items():
        if mine[k] != v:
            raise SceneError(f"{where}: the deck was written for {k} = {v}, the scene has "
                             f"{mine[k]}: not the scene of this deck")


def read_deck_scene(deck_dir):
    """(Scene, stop_threshold [s]) of a deck's ``scene.toml``; None when the deck has
    none (written before the deck carried its scene)."""
    from clogmodel.scenefile import load_scene_file
    path = Path(deck_dir) / DECK_SCENE
    if not path.exists():
        return None
    scene, params = load_scene_file(path)
    # a deck's law is elastic (write_deck refuses a relaxing one); a scene.toml written
    # before the relaxing law has no relax field, which today's default would fill in
    return scene.elastic(), float(params.analysis.stop_threshold)
