"""A first run says what it does, and a stopped one leaves nothing behind.

* numba compiles the kernels on their first use (~20-30 s for the model, minutes for
  the DEM): one line says so, only when the cache lacks them;
* Ctrl-C anywhere in a `clog` command is one line, exit 130 (SIGTERM: 143), with no
  traceback and no temporary directory left;
* a run killed outright (SIGKILL) leaves its temporary directory, and the next run
  removes it with one line, but only ours (our pattern, this machine, a dead process).
"""
import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest

from clogmodel import jitcache
from clogmodel.cli import main
from clogmodel.outdir import _host_tag, clean_stale, stage_dir, temp_prefix

TINY = ["--set", "fill.grains=200"]
CLOG = [sys.executable, "-m", "clogmodel.cli"]


def _dead_pid() -> int:
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


# ------------------------------------------------------------------ the first compile
def test_is_cached_follows_numbas_index(tmp_path):
    """A cache=True function: not cached before its first call, cached after it in this
    process, and cached for a new process (the index on disk)."""
    (tmp_path / "jitmod_first_use.py").write_text(textwrap.dedent("""\
        from numba import njit

        @njit(cache=True)
        def f(x):
            return x + 1
    """))
    code = ("import sys; sys.path.insert(0, sys.argv[1]); import jitmod_first_use as m; "
            "from clogmodel.jitcache import is_cached; a = is_cached([m.f]); m.f(1); "
            "print(a, is_cached([m.f]))")
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"))
    first = subprocess.run([sys.executable, "-c", code, str(tmp_path)], env=env,
                           capture_output=True, text=True, check=True).stdout.split()
    again = subprocess.run([sys.executable, "-c", code, str(tmp_path)], env=env,
                           capture_output=True, text=True, check=True).stdout.split()
    assert first == ["False", "True"] and again == ["True", "True"]


def test_the_notice_is_said_once_and_only_when_due(capsys, monkeypatch):
    monkeypatch.setattr(jitcache, "is_cached", lambda d: False)
    jitcache._forget()
    assert jitcache.say_if_compiling("the X kernels", [], "5 s", "clog x")
    assert not jitcache.say_if_compiling("the X kernels", [], "5 s", "clog x")
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert err.startswith("clog x: compiling the X kernels (numba, first use") and \
        "~5 s, once" in err
    monkeypatch.setattr(jitcache, "is_cached", lambda d: True)
    jitcache._forget()
    assert not jitcache.say_if_compiling("the X kernels", [], "5 s", "clog x")
    assert capsys.readouterr().err == ""
    jitcache._forget()


def test_model_notice_only_without_the_cache(tmp_path):
    """The model's check in a fresh process: a line with an empty cache, none with the
    cache a run has filled (this process's run fills it first)."""
    from clogmodel import Scene, analysis, simulate
    # compiled or loaded, every kernel the check looks at (the run's and the summary's):
    # in the cache now, also after an edit dropped them all (clogmodel.jitcache)
    analysis.summary(simulate(Scene(grains=50), seed=1))
    code = "from clogmodel.model import compile_notice; print(compile_notice('clog run'))"
    warm = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert warm.stdout.split() == ["False"] and warm.stderr == "", warm.stderr
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "empty"))
    cold = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                          text=True)
    assert cold.stdout.split() == ["True"]
    assert cold.stderr.startswith("clog run: compiling the reduced model's kernels "
                                  "(numba, first use") and cold.stderr.count("\n") == 1


def test_dem_notice_without_the_cache(tmp_path):
    code = ("from dem_reference.engine import compile_notice; "
            "print(compile_notice('clog dem run'))")
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "empty"))
    cold = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                          text=True)
    assert cold.stdout.split() == ["True"], cold.stderr
    assert cold.stderr.startswith("clog dem run: compiling the DEM's kernels (numba, "
                                  "first use") and "~1-3 min, once" in cold.stderr


def test_first_clog_run_says_so_and_ctrl_c_is_one_line(tmp_path):
    """`timeout -s INT 3 clog run` on an empty numba cache: the compile's line, then
    Ctrl-C in the compile is `clog run: interrupted`, exit 130, no traceback, and
    nothing written."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "empty"))
    r = subprocess.run(["timeout", "--preserve-status", "-s", "INT", "3", *CLOG, "run", "--out", "rec"],
                       cwd=tmp_path, env=env, capture_output=True, text=True)
    assert r.returncode == 130, r.stderr
    assert "Traceback" not in r.stderr
    lines = r.stderr.splitlines()
    assert lines[0].startswith("clog run: compiling the reduced model's kernels")
    assert lines[-1] == "clog run: interrupted" and len(lines) == 2, r.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["empty"]


@pytest.mark.parametrize("how", ["raised", "signalled"])
def test_an_interrupt_swallowed_in_the_compile_stops_the_command(tmp_path, capsys,
                                                                 monkeypatch, how):
    """Ctrl-C while numba compiles often lands in a finalizer (``__del__``, which the
    compiler runs by the thousand), where Python cannot raise it and hands it to
    sys.unraisablehook. The command must stop at its next step, not finish and write
    its record before it says it was interrupted, and print no "Exception ignored"
    traceback (both seen in test_first_clog_run_says_so_and_ctrl_c_is_one_line under
    load: the hook's re-raise ran inside the hook, where it was swallowed again).
    raised: the handler raises in the finalizer; signalled: the signal itself arrives
    there."""
    import clogmodel.cli as cli
    import clogmodel.model as M
    real = M.simulate

    class Finalized:
        def __del__(self):
            if how == "raised":
                cli._raise_interrupt(signal.SIGINT, sys._getframe())
            else:
                os.kill(os.getpid(), signal.SIGINT)
                for _ in range(100):       # the handler runs at one of these steps
                    len([])

    def simulate(*a, **k):          # the signal arrives inside a finalizer
        Finalized()
        return real(*a, **k)
    monkeypatch.setattr(M, "simulate", simulate)
    old_int = signal.signal(signal.SIGINT, signal.default_int_handler)
    out = tmp_path / "rec"
    try:
        assert main(["run", *TINY, "--no-plot", "--out", str(out)]) == 130
    finally:
        signal.signal(signal.SIGINT, old_int)
    err = capsys.readouterr().err
    assert err.splitlines()[-1] == "clog run: interrupted", err
    assert "Traceback" not in err and "Exception ignored" not in err, err
    assert not out.exists() and os.listdir(tmp_path) == []
    assert sys.getprofile() is None


# ------------------------------------------------------------- Ctrl-C and SIGTERM in-run
@pytest.mark.parametrize("sig, rc, line", [(signal.SIGINT, 130, "clog run: interrupted"),
                                           (signal.SIGTERM, 143,
                                            "clog run: interrupted (SIGTERM)")])
def test_signal_while_writing_leaves_nothing(tmp_path, capsys, monkeypatch, sig, rc, line):
    """The signal arrives while the record is being written (in discharge.png): one
    line, the exit code, and neither the record nor its temporary directory is left."""
    import clogmodel.plot

    def plot(rec, path):
        os.kill(os.getpid(), sig)
        time.sleep(5)                        # the handler raises before this ends
        raise AssertionError("the signal did not interrupt")
    monkeypatch.setattr(clogmodel.plot, "plot_discharge", plot)
    # Ctrl-C as a terminal delivers it: a session started in the background (nohup, &)
    # inherits SIGINT ignored, and then no Ctrl-C reaches any program
    old_int = signal.signal(signal.SIGINT, signal.default_int_handler)
    out = tmp_path / "k_TERM_rec"
    t0 = time.monotonic()
    try:
        assert main(["run", *TINY, "--out", str(out)]) == rc
    finally:
        signal.signal(signal.SIGINT, old_int)
    assert time.monotonic() - t0 < 4
    err = capsys.readouterr().err
    assert err.splitlines()[-1] == line and "Traceback" not in err
    assert list(tmp_path.iterdir()) == []
    assert signal.getsignal(signal.SIGTERM) is not None   # restored, not left raising


def test_ctrl_c_in_any_command_is_one_line(tmp_path, capsys, monkeypatch):
    import clogmodel.sweep

    def stop(*a, **k):
        raise KeyboardInterrupt
    monkeypatch.setattr("calibration.cli.cmd_calibrate", stop)
    rec = tmp_path / "r"
    assert main(["run", *TINY, "--no-plot", "--out", str(rec)]) == 0
    capsys.readouterr()
    assert main(["calibrate", str(rec), "--out", str(tmp_path / "f.toml")]) == 130
    err = capsys.readouterr().err
    assert err == "clog calibrate: interrupted\n"
    monkeypatch.setattr(clogmodel.sweep, "load_sweep", stop)
    assert main(["sweep", "x.toml", "--out", str(tmp_path / "s")]) == 130
    assert capsys.readouterr().err == "clog sweep: interrupted\n"


# ---------------------------------------------------------------- SIGKILL's leftovers
def test_temp_names_carry_host_and_pid(tmp_path):
    d = stage_dir(tmp_path / "rec")
    assert d.name.startswith(f".rec.tmp-{_host_tag()}-{os.getpid()}-")
    assert clean_stale(tmp_path) == [] and d.exists()      # ours, alive: kept
    d.rmdir()


def test_next_run_removes_only_stale_temp_dirs_of_ours(tmp_path, capsys):
    dead = _dead_pid()
    stale = tmp_path / f".rec.tmp-{_host_tag()}-{dead}-abcd1234"
    stale_old = tmp_path / f".other.old-{_host_tag()}-{dead}-zz_9yy88"
    live = tmp_path / f"{temp_prefix('rec')}live0000"          # this process: alive
    other_host = tmp_path / f".rec.tmp-0badc0de-{dead}-abcd1234"
    legacy = tmp_path / ".rec.tmp-abcd1234"                    # no pid: not judged
    theirs = tmp_path / ".cache.tmp-x"
    for d in (stale, stale_old, live, other_host, legacy, theirs):
        d.mkdir()
        (d / "record.json").write_text("{}")
    link = tmp_path / f".rec.tmp-{_host_tag()}-{dead}-link0000"
    link.symlink_to(theirs)
    assert main(["run", *TINY, "--no-plot", "--out", str(tmp_path / "rec")]) == 0
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if "removed" in ln]
    assert len(lines) == 1 and lines[0].startswith(
        "clog run: removed 2 temporary directories left by a killed run (process "
        f"{dead}, gone)"), err
    left = sorted(p.name for p in tmp_path.iterdir())
    assert left == sorted([live.name, other_host.name, legacy.name, theirs.name,
                           link.name, "rec"])
    assert (theirs / "record.json").exists()


def test_dem_stage_of_a_killed_fill_is_removed_and_a_live_one_refused(tmp_path, capsys):
    from clogmodel.scene import SceneError
    from dem_reference.cli import OWNER, _check_not_running
    stage = tmp_path / ".dem600.run"
    stage.mkdir()
    (stage / OWNER).write_text(f"{_host_tag()} {_dead_pid()}\n")
    _check_not_running(stage)
    assert not stage.exists()
    assert capsys.readouterr().err == (f"clog dem run: removed {stage}, left by a run killed "
                                       "during its fill (nothing in it to resume)\n")
    stage.mkdir()
    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    try:
        (stage / OWNER).write_text(f"{_host_tag()} {sleeper.pid}\n")
        with pytest.raises(SceneError, match=f"another clog dem run \\(process "
                                             f"{sleeper.pid} on this machine\\)"):
            _check_not_running(stage)
    finally:
        sleeper.kill()
        sleeper.wait()
    (stage / "args.json").write_text("{}")      # resumable: kept for --resume
    _check_not_running(stage)
    assert (stage / "args.json").exists()
