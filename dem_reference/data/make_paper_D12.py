"""The paper's own scene in the DEM, from the pour to empty.

    python dem_reference/data/make_paper_D12.py [--threads 2] [--work runs/paper_D12]

Runs (or, when its stage exists, resumes: a killed run continues from its last
checkpoint with the same bits)

    clog dem run --set silo.orifice=0.012 --set species.hyd.relaxed_fraction=1 --seed 1 --duration 600 --checkpoint-every 5 \\
        --snapshot-every 0.5 --snapshot-formats npz --out runs/paper_D12

that is the built-in scene (40 cm cell, gap 6.12 mm, 10,000 grains, 10 % hard, the
paper's materials and mu_hyd-hf = 0.2, the paper's elastic Hertz-Mindlin law) with D = 12 mm, poured (fill seed 1) and
discharged with the paper's clog check and flush until it empties or stalls (600 s is
only a cap), multirate (8 sub-steps). Then it copies the record (exits, clogs, series,
record.json: a few hundred kB) into dem_reference/data/paper_D12 with ``made_by`` and
``command`` in its meta, and, of each snapshot, only the grains the paper's Fig. 7 and
Fig. 9 read (the strip one grain wide above the orifice and the grains within 4 d of
it; paper.data.snapshot_tables), so the shipped snapshots stay small, and the
overlaps of the full silo at the opening, from the first snapshot whole, into the
meta's ``full_silo_overlaps`` (as the paper means them: the largest pair, the typical
overlap at the bottom, the indentation).
Wall time and commit are in the record's meta (wall_time counts every segment).
"""
from __future__ import annotations

import argparse
import json
import shutil
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
ARGS = ["--set", "silo.orifice=0.012", "--set", "species.hyd.relaxed_fraction=1", "--seed", "1", "--duration", "600",
        "--checkpoint-every", "5", "--snapshot-every", "0.5", "--snapshot-formats", "npz"]
RECORD_FILES = ("exits.parquet", "clogs.parquet", "series.parquet", "record.json")


def full_silo_overlaps(snapshot: Path, band: float = 0.03) -> dict:
    """Overlaps of the grain pairs in the full silo (the snapshot at the opening), as
    the paper means them ("a maximum particle overlap of around 10 % ... usually found
    in the bottom"; "indent the grains by approximately 1.3 mm"): the largest pair
    overlap / (R_i + R_j) and its height [m], the mean and 95th percentile of the pairs
    whose contact lies within ``band`` [m] of the bottom, and their hydrogel-hydrogel
    overlap in mm."""
    from scipy.spatial import cKDTree
    with np.load(snapshot, allow_pickle=False) as z:
        x, r, sp, t = z["x"], z["radius"], z["species"], float(z["t"])
    pairs = cKDTree(x).query_pairs(2 * r.max(), output_type="ndarray")
    i, j = pairs[:, 0], pairs[:, 1]
    rs = r[i] + r[j]
    ov = (rs - np.linalg.norm(x[i] - x[j], axis=1)) / rs
    m = ov > 0
    i, j, ov, rs = i[m], j[m], ov[m], rs[m]
    y = 0.5 * (x[i, 1] + x[j, 1])
    b = y < band
    soft = (sp[i] == 0) & (sp[j] == 0)
    k = int(np.argmax(ov))
    return {"t": t, "grains": int(len(x)), "contacts": int(m.sum()),
            "max": float(ov[k]), "max_y": float(y[k]), "band_m": band,
            "bottom_contacts": int(b.sum()), "bottom_mean": float(ov[b].mean()),
            "bottom_p95": float(np.percentile(ov[b], 95)),
            "bottom_hyd_hyd_mean_mm": float((ov[b & soft] * rs[b & soft]).mean() * 1e3),
            "bed_top_m": float(x[:, 1].max() + r.max()),
            "note": "pairs only (walls left out); overlap / (R_i + R_j); mm: the overlap "
                    "of the two grains together"}


def crop_snapshot(src: Path, dst: Path, diameter: float, reach: float = 4.0) -> None:
    """Keep the grains of Fig. 7's strip (|x - xc| < d/2) and Fig. 9's orifice region
    (within ``reach`` d of the orifice centre) of one npz snapshot."""
    with np.load(src, allow_pickle=False) as z:
        s = {k: z[k] for k in z.files}
    box = np.asarray(s["box"], float)
    xc = 0.5 * (box[0][0] + box[0][1])
    x = np.asarray(s["x"], float)
    keep = (np.abs(x[:, 0] - xc) < diameter / 2) | (
        (x[:, 0] - xc) ** 2 + x[:, 1] ** 2 < (reach * diameter) ** 2)
    n = x.shape[0]
    out = {k: (v[keep] if v.ndim >= 1 and v.shape[0] == n else v) for k, v in s.items()}
    np.savez_compressed(dst, **out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--work", default=str(ROOT / "runs" / "paper_D12"))
    ap.add_argument("--commit", default=None,
                    help="the commit the run was made with, for the meta (default: HEAD now)")
    a = ap.parse_args(argv)
    from clogmodel import load_record
    from clogmodel.cli import main as clog
    work = Path(a.work)
    stage = work.with_name(f".{work.name}.run")
    if not (work / "record.json").exists():
        cmd = (["dem", "run", "--resume", str(work)] if stage.exists()
               else ["dem", "run", *ARGS, "--out", str(work)])
        rc = clog(cmd + ["--threads", str(a.threads)])
        if rc != 0:
            return rc
    dst = HERE / "paper_D12"
    if dst.exists():
        shutil.rmtree(dst)
    dst.mkdir()
    for f in RECORD_FILES:
        shutil.copy2(work / f, dst / f)
    meta = json.loads((dst / "record.json").read_text())
    meta["made_by"] = "dem_reference/data/make_paper_D12.py"
    if a.commit is None:
        import subprocess
        a.commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT,
                                  capture_output=True, text=True).stdout.strip() or "unknown"
    meta["commit"] = a.commit
    meta["command"] = "clog " + " ".join(["dem", "run", *ARGS, "--out", "runs/paper_D12",
                                          "--threads", str(a.threads)])
    snaps = sorted((work / "snapshots").glob("*.npz"))
    if snaps:
        meta["full_silo_overlaps"] = full_silo_overlaps(snaps[0])
    (dst / "record.json").write_text(json.dumps(meta, indent=1, sort_keys=True))
    d = load_record(dst).scene.diameter
    if snaps:
        (dst / "snapshots").mkdir()
        for p in snaps:
            crop_snapshot(p, dst / "snapshots" / p.name, d)
    size = sum(f.stat().st_size for f in dst.rglob("*") if f.is_file())
    print(f"{dst}: {len(snaps)} cropped snapshots, {size / 1e6:.1f} MB in all")
    return 0


if __name__ == "__main__":
    sys.exit(main())
