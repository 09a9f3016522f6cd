"""Bring a campaign worktree's output into this checkout's out/ for a commit at a stop.

    python calibration/data/relax_campaign/sync_out.py SRC

SRC: the root of the checkout the campaign ran in (a worktree at the campaign's DEM,
PLAN.md addendum 5). For every part under SRC's out/ (the sweeps' parts, out/trade/*):
finished records (a directory with record.json) are copied when this out/ lacks them;
the stage of an unfinished run (.NAME.run/: packing and last checkpoint) replaces this
out/'s, so that the next block resumes it; the sweeps' result parts, sweep.json and the
workers' logs are copied. A stage here whose run is finished is removed (the record is
kept). Locks and a stage's owner.txt are not copied. Prints what it did, one line.
"""
from __future__ import annotations

import shutil
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
SKIP = {".lock", "owner.txt"}


def _copytree(a: Path, b: Path) -> None:
    tmp = b.with_name(b.name + ".sync-tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    shutil.copytree(a, tmp, ignore=lambda d, names: [n for n in names if n in SKIP])
    if b.exists():
        shutil.rmtree(b)
    tmp.rename(b)


def sync(src_out: Path, dst_out: Path) -> dict:
    n = {"records": 0, "stages": 0, "removed": 0, "files": 0}
    for d in sorted(p for p in src_out.rglob("*") if p.is_dir()):
        rel = d.relative_to(src_out)
        if any(part.endswith(".run") or part.endswith(".sync-tmp") for part in rel.parts[:-1]):
            continue
        if (d / "record.json").exists() and not d.name.startswith("."):
            if not (dst_out / rel / "record.json").exists():
                _copytree(d, dst_out / rel)
                n["records"] += 1
        elif d.name.startswith(".") and d.name.endswith(".run"):
            done = src_out / rel.parent / d.name[1:-4]
            if not (done / "record.json").exists():
                _copytree(d, dst_out / rel)
                n["stages"] += 1
    for f in src_out.rglob("*"):
        rel = f.relative_to(src_out)
        if f.is_file() and not any(p.endswith(".run") for p in rel.parts) and (
                f.suffix == ".parquet" and "results" in rel.parts or f.name == "sweep.json"
                or f.suffix == ".log"):
            (dst_out / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(f, dst_out / rel)
            n["files"] += 1
    for st in list(dst_out.rglob(".*.run")):
        if st.is_dir() and (st.parent / st.name[1:-4] / "record.json").exists():
            shutil.rmtree(st)
            n["removed"] += 1
    return n


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1:
        print("usage: sync_out.py SRC (the checkout the campaign ran in)", file=sys.stderr)
        return 2
    src = Path(argv[0]) / "calibration" / "data" / "relax_campaign" / "out"
    if not src.is_dir():
        print(f"sync_out: error: {src}: no campaign output there", file=sys.stderr)
        return 2
    if src.resolve() == (HERE / "out").resolve():
        print("sync_out: error: SRC is this checkout", file=sys.stderr)
        return 2
    n = sync(src, HERE / "out")
    print(f"sync_out: {n['records']} record(s) and {n['stages']} stage(s) copied, "
          f"{n['files']} result/log file(s), {n['removed']} finished stage(s) removed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
