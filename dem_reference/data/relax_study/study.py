"""Runs of the relaxing-contact study (PLAN.md beside this file): each scene's fills
poured once, each packing discharged with the elastic and with the relaxing hydrogel
law under the experiment's protocol (flush wait 8 s), records written to records/.

Resumable: a finished record is skipped, a packing is kept in the work directory, and a
run in progress continues from its checkpoint (bit-identical to an uninterrupted run).

    python dem_reference/data/relax_study/study.py [--stage A|B] [--threads 2]
    python dem_reference/data/relax_study/study.py --grid TAU,PHI --laws relax   # a grid point
    python dem_reference/data/relax_study/study.py --fills 3,4,5 --grid 2,0.4    # B2's new fills
    python dem_reference/data/relax_study/study.py --stage B --part 0/2 --threads 1 &
    python dem_reference/data/relax_study/study.py --stage B --part 1/2 --threads 1  # 2 cores

(The same bits at any thread count, so two single-thread parts give the same records.)
"""
from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent

# the law's first point (PLAN.md): tau [s], relaxed fraction [-]
TAU, PHI = 2.0, 0.7
FLUSH_WAIT = 8.0      # [s] the experiment's protocol
DURATION = 40.0       # [s] of discharge
FILLS = (0, 1, 2)
STAGES = {"A": [(0.011, 0.10)],
          "B": [(0.012, 0.10), (0.011, 0.0), (0.012, 0.0)]}


GRID = [(tau, phi) for tau in (0.5, 2.0, 8.0) for phi in (0.4, 0.55, 0.7)]   # PLAN.md


def scene_of(orifice: float, x_hf: float, relax: bool, tau: float = TAU, phi: float = PHI):
    """The study's scene [m, -]: the paper's materials in a 15 cm cell, 2250 grains,
    the hydrogel relaxing (tau [s], phi [-]) or elastic."""
    from clogmodel import Scene, Silo
    sc = Scene()
    sc = sc.replace(silo=dataclasses.replace(sc.silo, width=0.15, orifice=orifice),
                    grains=2250, x_hf=x_hf).elastic()
    if relax:
        soft = dataclasses.replace(sc.soft, relax_time=tau, relaxed_fraction=phi)
        sc = sc.replace(species=(soft, sc.hard))
    return sc


def name_of(orifice: float, x_hf: float, fill: int, law: str) -> str:
    return f"D{orifice * 1e3:g}-x{x_hf * 100:g}-f{fill}-{law}"


def law_name(tau: float, phi: float) -> str:
    """'relax' for the first point, 'relax-tTAU-pPHI' for another grid point."""
    return "relax" if (tau, phi) == (TAU, PHI) else f"relax-t{tau:g}-p{phi:g}"


def run_one(orifice, x_hf, fill_seed, law, work: Path, threads: int, tau: float = TAU,
            phi: float = PHI) -> Path:
    """One record (skipped if written): the packing of (scene, fill), then the discharge
    (law "elastic" or "relax" at (tau [s], phi [-]))."""
    from dem_reference.silo import Packing, Protocol, discharge, fill
    from dem_reference.system import DEMSettings
    tag = law if law == "elastic" else law_name(tau, phi)
    out = HERE / "records" / name_of(orifice, x_hf, fill_seed, tag)
    if (out / "record.json").exists():
        return out
    settings = DEMSettings(threads=threads)
    protocol = Protocol(flush_wait=FLUSH_WAIT)
    work.mkdir(parents=True, exist_ok=True)
    pk_path = work / f"packing-{name_of(orifice, x_hf, fill_seed, 'fill')}.npz"
    if pk_path.exists():
        packing = Packing.load(pk_path)
    else:
        t = time.perf_counter()
        packing = fill(scene_of(orifice, x_hf, False), fill_seed, settings, protocol,
                       progress=True)
        tmp = pk_path.with_name(pk_path.stem + ".tmp.npz")
        packing.save(tmp)
        os.replace(tmp, pk_path)
        print(f"poured {pk_path.name} in {time.perf_counter() - t:.0f} s", flush=True)
    t = time.perf_counter()
    rec = discharge(scene_of(orifice, x_hf, law == "relax", tau, phi), duration=DURATION,
                    packing=packing, settings=settings, protocol=protocol, progress=True,
                    checkpoint=work / f"ckpt-{out.name}.npz", checkpoint_every=2.0)
    rec.save(out)
    (work / f"ckpt-{out.name}.npz").unlink(missing_ok=True)
    print(f"{out.name}: {time.perf_counter() - t:.0f} s wall", flush=True)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stage", choices=sorted(STAGES), default="A")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--work", default="runs/relax_study", help="packings and checkpoints")
    ap.add_argument("--laws", default="elastic,relax")
    ap.add_argument("--fills", default=",".join(map(str, FILLS)),
                    help="fill seeds (PLAN.md: 0,1,2 for stages A and B; 3,4,5 for rule B2)")
    ap.add_argument("--part", default="0/1", metavar="K/N",
                    help="only every N-th (scene, fill) from the K-th (both laws of a fill "
                         "stay in one part: they share its packing)")
    ap.add_argument("--grid", default=None, metavar="TAU,PHI",
                    help="the relaxing law at this point of PLAN.md's grid")
    a = ap.parse_args(argv)
    tau, phi = (TAU, PHI) if a.grid is None else (float(v) for v in a.grid.split(","))
    if (tau, phi) not in GRID:
        ap.error(f"--grid {a.grid}: not a point of PLAN.md's grid {GRID}")
    try:
        fills = [int(v) for v in a.fills.split(",")]
    except ValueError:
        ap.error(f"--fills {a.fills}: comma-separated integers expected")
    try:
        k, n = (int(v) for v in a.part.split("/"))
        assert 0 <= k < n
    except (ValueError, AssertionError):
        ap.error(f"--part {a.part}: K/N with 0 <= K < N expected")
    todo = [(o, x, f) for o, x in STAGES[a.stage] for f in fills]
    for orifice, x_hf, f in todo[k::n]:
        for law in a.laws.split(","):
            run_one(orifice, x_hf, f, law, Path(a.work), a.threads, tau, phi)
    return 0


if __name__ == "__main__":
    sys.exit(main())
