"""The same grains in the peer, LIGGGHTS 3.8: hold a packing in both codes and compare
the states by one analysis.

:func:`hold_ours` and :func:`hold_liggghts` continue a packing for a given time with the
orifice plugged, from the same positions and velocities and with the same time step
and skin; :func:`overlap_stats` reads a state from its centres and radii only, so both
codes are measured by the same code. With the same Hertz-Mindlin law the two static
states must agree (bench/peer_physics.py, tests/test_dem_peer.py). SI units: [m], [s].
"""
from __future__ import annotations

import re
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

__all__ = ["overlap_stats", "hold_ours", "hold_liggghts", "read_last_dump"]


def overlap_stats(pos, rad, bottom_y: float = 0.0) -> dict:
    """Overlap statistics of a packing from its centres pos (n, 3) [m] and radii (n,)
    [m]: grain-grain overlaps delta / (R_i + R_j) (``pair_max``, ``pair_p99``,
    ``pair_median``, ``pair_mean``), ``contacts_per_grain``, and overlaps
    (R - (y - bottom_y)) / (2 R) of the grains on the bottom plane (``bottom_max``,
    ``bottom_median``, ``bottom_grains``). Fractions of the contact diameter [-]."""
    from scipy.spatial import cKDTree
    pos = np.asarray(pos, float)
    rad = np.asarray(rad, float)
    pairs = cKDTree(pos).query_pairs(2.0 * rad.max(), output_type="ndarray")
    i, j = pairs[:, 0], pairs[:, 1]
    rs = rad[i] + rad[j]
    ov = (rs - np.linalg.norm(pos[i] - pos[j], axis=1)) / rs
    ov = ov[ov > 0]
    ob = (rad - (pos[:, 1] - bottom_y)) / (2 * rad)
    ob = ob[ob > 0]
    return {"pair_max": float(ov.max()) if ov.size else 0.0,
            "pair_p99": float(np.percentile(ov, 99)) if ov.size else 0.0,
            "pair_median": float(np.median(ov)) if ov.size else 0.0,
            "pair_mean": float(ov.mean()) if ov.size else 0.0,
            "contacts_per_grain": 2.0 * ov.size / len(pos),
            "bottom_max": float(ob.max()) if ob.size else 0.0,
            "bottom_median": float(np.median(ob)) if ob.size else 0.0,
            "bottom_grains": int(ob.size)}


def read_last_dump(path):
    """Centres (n, 3) [m] and radii (n,) [m] of the last frame of a LAMMPS/LIGGGHTS
    custom dump with columns id x y z radius (any order, more allowed), sorted by id."""
    lines = Path(path).read_text().splitlines()
    k = max(i for i, line in enumerate(lines) if line.startswith("ITEM: ATOMS"))
    cols = lines[k].split()[2:]
    a = np.array([[float(v) for v in line.split()] for line in lines[k + 1:] if line.strip()])
    a = a[np.argsort(a[:, cols.index("id")])]
    return a[:, [cols.index(c) for c in ("x", "y", "z")]], a[:, cols.index("radius")]


def hold_ours(scene, packing, hold_time: float, settings=None):
    """Our DEM holds ``packing`` for ``hold_time`` [s] with the orifice closed.
    Returns (pos [m], rad [m], wall seconds, the System)."""
    from .system import DEMSettings, System
    settings = settings or DEMSettings()
    top = max(scene.silo.height, float(packing.pos[:, 1].max()) + scene.diameter)
    s = System(scene, packing.pos, packing.species, vel=packing.vel, omega=packing.omega,
               settings=settings, closed=True, top=top)
    t = time.perf_counter()
    s.run_for(hold_time)
    return s.P.pos.copy(), s.P.rad.copy(), time.perf_counter() - t, s


def hold_liggghts(scene, packing, steps: int, dt: float, skin: float, ranks: int = 1):
    """LIGGGHTS holds ``packing`` for ``steps`` steps of ``dt`` [s] (skin [m]) with the
    orifice plugged. Returns (pos [m], rad [m], LIGGGHTS loop seconds), or raises
    RuntimeError with LIGGGHTS's last output (FileNotFoundError if not installed)."""
    from .liggghts import DeckSettings, write_packing_deck
    exe = shutil.which("liggghts")
    if exe is None:
        raise FileNotFoundError("liggghts is not installed (apt-get install -y liggghts)")
    cmd = [exe, "-in", "in.packing", "-log", "none"]
    if ranks > 1:
        cmd = [shutil.which("mpirun") or "mpirun", "--allow-run-as-root", "--oversubscribe",
               "-np", str(ranks)] + cmd
    with tempfile.TemporaryDirectory() as d:
        write_packing_deck(scene, packing.pos, packing.species, d, steps,
                           DeckSettings(dt=dt, skin=skin, thermo_every=max(1, steps)),
                           vel=packing.vel, omega=packing.omega, closed=True,
                           dump_final=True)
        r = subprocess.run(cmd, cwd=d, capture_output=True, text=True, timeout=3600)
        if r.returncode != 0 or "ERROR" in r.stdout:
            raise RuntimeError("LIGGGHTS failed: " + (r.stdout + r.stderr)[-500:])
        pos, rad = read_last_dump(Path(d) / "final.dump")
    m = re.findall(r"Loop time of (\S+)", r.stdout)
    return pos, rad, float(m[-1]) if m else float("nan")
