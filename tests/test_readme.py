"""README's calibrate example on the shipped experiment files runs as written."""
import re
import shlex
from pathlib import Path

from clogmodel.cli import main

ROOT = Path(__file__).parents[1]


def readme_command(needle: str) -> list[str]:
    """The README command line (continuation lines joined) that contains needle."""
    text = ROOT.joinpath("README.md").read_text().replace("\\\n", " ")
    lines = [ln for ln in text.splitlines() if ln.startswith("clog ") and needle in ln]
    assert len(lines) == 1, lines
    return shlex.split(lines[0].split("#")[0])


def test_readme_calibrate_experiment_example(tmp_path, monkeypatch, capsys):
    argv = readme_command("--experiment examples/mass.csv")
    assert argv[0] == "clog"
    for f in ("examples/mass.csv", "examples/clogs.csv", "examples/experiment.toml"):
        assert f in argv and (ROOT / f).exists()
    argv = [str(ROOT / a) if a.startswith("examples/") else a for a in argv[1:]]
    monkeypatch.chdir(tmp_path)            # its --out lands here
    assert main(argv + ["--no-plot"]) == 0
    out = capsys.readouterr().out
    assert not re.search(r"\bnan\b", out)
    out_file = tmp_path / argv[argv.index("--out") + 1]
    assert out_file.exists() and (out_file.parent / "report.md").exists()


def test_readme_says_to_activate_and_creates_what_it_calibrates_on():
    text = ROOT.joinpath("README.md").read_text()
    assert ". .venv/bin/activate" in text
    for run in ("runs/b", "runs/c"):
        made = text.find(f"--out {run}")
        used = min(i for i in (text.find(f"calibrate runs/a {run}"),
                               text.find(f"validate fitted/params.toml {run}")) if i >= 0)
        assert 0 <= made < used, run
    assert "examples/sweep.toml" in text
    assert "[random]" in ROOT.joinpath("examples/sweep.toml").read_text()
