"""sync_out.py brings a campaign worktree's output into the checkout for a stop's commit:
finished records copied (never replaced), unfinished runs' stages replaced by the newer
ones, finished runs' stages removed, locks and owner.txt left behind."""
from pathlib import Path

from script_loader import load_script

SCRIPT = Path(__file__).parents[1] / "calibration" / "data" / "relax_campaign" / "sync_out.py"


def _mod():
    return load_script(SCRIPT)


def _put(p: Path, text="x"):
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(text)


def test_records_stages_and_results_come_over(tmp_path):
    src, dst = tmp_path / "src", tmp_path / "dst"
    _put(src / "fit" / "records" / "00000-000" / "record.json", "new")
    _put(src / "fit" / "records" / "00000-001" / "record.json")
    _put(src / "fit" / "records" / ".00000-002.run" / "checkpoint.npz", "t=90")
    _put(src / "fit" / "records" / ".00000-002.run" / "owner.txt")
    _put(src / "fit" / "results" / "part-000001-1.parquet")
    _put(src / "fit" / "sweep.json")
    _put(src / "fit" / ".lock")
    _put(src / "trade" / "elastic" / "fill31" / "record.json")
    _put(dst / "fit" / "records" / "00000-000" / "record.json", "kept")
    _put(dst / "fit" / "records" / ".00000-001.run" / "checkpoint.npz", "stale")
    _put(dst / "fit" / "records" / ".00000-002.run" / "checkpoint.npz", "t=40")
    n = _mod().sync(src, dst)
    assert n == {"records": 2, "stages": 1, "removed": 1, "files": 2}
    r = dst / "fit" / "records"
    assert (r / "00000-000" / "record.json").read_text() == "kept"     # never replaced
    assert (r / "00000-001" / "record.json").exists()
    assert not (r / ".00000-001.run").exists()                         # its run finished
    assert (r / ".00000-002.run" / "checkpoint.npz").read_text() == "t=90"
    assert not (r / ".00000-002.run" / "owner.txt").exists()
    assert not (dst / "fit" / ".lock").exists()
    assert (dst / "fit" / "results" / "part-000001-1.parquet").exists()
    assert (dst / "trade" / "elastic" / "fill31" / "record.json").exists()


def test_refused_without_a_campaign_there(tmp_path, capsys):
    assert _mod().main([str(tmp_path)]) == 2
    assert capsys.readouterr().err.count("\n") == 1
