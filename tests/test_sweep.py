"""Sweeps: reproducible seeds, resume without recomputing, the dask path."""
import pandas as pd
import pytest

from clogmodel import SceneError
from clogmodel.cli import main
from clogmodel.sweep import load_sweep, read_results, run_seed, run_sweep

SWEEP = """
[sweep]
seed = 7
repetitions = 3
[base]
fill = {grains = 1500}
[grid]
"silo.orifice" = [0.011, 0.012]
"mixture.x_hf" = [0.0, 0.1]
"""


def _key(df):
    return df.sort_values(["point_key", "repetition"]).reset_index(drop=True).drop(
        columns=["wall_time"])


@pytest.fixture
def sweep_file(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text(SWEEP)
    return p


def test_grid_and_seeds_do_not_depend_on_workers(sweep_file, tmp_path):
    sw = load_sweep(sweep_file)
    assert len(sw.points) == 4 and sw.n_runs == 12
    a = run_sweep(sw, tmp_path / "a", workers=1, chunk=1, progress=False)
    b = run_sweep(sw, tmp_path / "b", workers=2, chunk=5, progress=False)
    pd.testing.assert_frame_equal(_key(a), _key(b))
    assert a["seed"].nunique() == 12
    assert run_seed(7, sw.point_key(0), 0) == run_seed(7, sw.point_key(0), 0)


def test_resume_does_not_recompute(sweep_file, tmp_path):
    sw = load_sweep(sweep_file)
    out = tmp_path / "r"
    partial = run_sweep(sw, tmp_path / "full", progress=False)
    # write the first 5 rows as if the sweep had been killed, then run again
    (out / "results").mkdir(parents=True)
    import json
    (out / "sweep.json").write_text((tmp_path / "full" / "sweep.json").read_text())
    done = _key(partial).head(5)
    done.assign(wall_time=-1.0).to_parquet(out / "results" / "part-000000-1.parquet")
    res = run_sweep(sw, out, progress=False)
    assert len(res) == 12
    assert (res["wall_time"] == -1.0).sum() == 5            # the 5 were not rerun
    pd.testing.assert_frame_equal(_key(res), _key(partial))  # and the rest agree
    json.loads((out / "sweep.json").read_text())


def test_a_different_sweep_in_the_same_directory_is_refused(sweep_file, tmp_path):
    run_sweep(load_sweep(sweep_file), tmp_path / "o", progress=False)
    sweep_file.write_text(SWEEP.replace("seed = 7", "seed = 8"))
    with pytest.raises(SceneError, match="different sweep"):
        run_sweep(load_sweep(sweep_file), tmp_path / "o", progress=False)


def test_bad_points_fail_before_running(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text('[grid]\n"silo.orifice" = [0.011, -0.01]\n')
    with pytest.raises(SceneError, match="sweep point 1.*silo.orifice = -0.01"):
        load_sweep(p)


def test_dask_cluster_gives_the_same_rows(sweep_file, tmp_path):
    distributed = pytest.importorskip("distributed", reason="dask.distributed not installed")
    sw = load_sweep(sweep_file)
    local = run_sweep(sw, tmp_path / "local", progress=False)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                  dashboard_address=None) as cluster:
        remote = run_sweep(sw, tmp_path / "dask", scheduler=cluster.scheduler_address,
                           chunk=4, progress=False)
    pd.testing.assert_frame_equal(_key(local), _key(remote))


def test_cli_sweep_and_plot(sweep_file, tmp_path, capsys):
    out = tmp_path / "c"
    assert main(["sweep", str(sweep_file), "--out", str(out), "--quiet"]) == 0
    assert len(read_results(out)) == 12
    assert main(["sweep", "plot", str(out)]) == 0
    assert (out / "plots" / "avalanche_D_xhf.png").exists()
    assert (out / "plots" / "flow_vs_D.png").exists()


def test_dem_engine_sweep_keeps_records(tmp_path):
    """A sweep may name the DEM: each run is a task of its own and keeps its record."""
    p = tmp_path / "dem.toml"
    p.write_text('[sweep]\nengine = "dem_reference"\nduration = 0.1\nseed = 1\n'
                 '[base]\nsilo = {width = 0.05, orifice = 0.012}\nfill = {grains = 60}\n')
    res = run_sweep(load_sweep(p), tmp_path / "out", progress=False)
    from clogmodel import analysis, load_record
    from clogmodel.engines import engine
    rec = load_record(tmp_path / "out" / "records" / "00000-000")
    assert len(res) == 1
    row = res.iloc[0]
    assert rec.engine == "dem_reference" and rec.seed == row["seed"]
    # the row is the kept record's summary, and the record is the DEM's own run of the
    # point with the row's seed, bit for bit (a sweep that mixed up seeds, points or
    # records, or wrote placeholder rows, fails here)
    s = analysis.summary(rec)
    assert row["grains_out"] == s["grains_out"] == len(rec.exits)
    assert row["t_end"] == s["t_end"] and row["clogs_all"] == s["clogs_all"]
    direct = engine("dem_reference").simulate(rec.scene, seed=int(row["seed"]), duration=0.1)
    assert direct.exits.equals(rec.exits) and direct.t_end == rec.t_end
    assert direct.series.equals(rec.series)


def test_dem_sweep_worker_killed_mid_point_resumes_bit_identical(tmp_path,
                                                                kill_after_checkpoint):
    """A DEM sweep killed (SIGKILL) while a point is running, after it has written a
    checkpoint: running the same command again continues that point from its checkpoint,
    and its record and result row equal an uninterrupted sweep's, bit for bit."""
    import pandas as pd

    from clogmodel import load_record
    from clogmodel.cli import main
    text = ('[sweep]\nengine = "dem_reference"\nduration = 0.3\ncheckpoint_every = 0.05\n'
            'seed = 2\n[base]\nsilo = {width = 0.05, orifice = 0.012}\nfill = {grains = 100}\n')
    p = tmp_path / "dem.toml"
    p.write_text(text)
    ref, out = tmp_path / "ref", tmp_path / "killed"
    assert main(["sweep", str(p), "--out", str(ref), "--quiet"]) == 0
    ckpt = out / "records" / ".00000-000.run" / "checkpoint.npz"
    kill_after_checkpoint(["sweep", str(p), "--out", str(out), "--quiet"], ckpt, "sweep")
    assert ckpt.exists() and not (out / "records" / "00000-000").exists()
    assert main(["sweep", str(p), "--out", str(out), "--quiet"]) == 0
    a, b = load_record(ref / "records" / "00000-000"), load_record(out / "records" / "00000-000")
    for name in ("exits", "clogs", "series"):
        pd.testing.assert_frame_equal(getattr(a, name), getattr(b, name), check_exact=True)
    ra = read_results(ref).drop(columns="wall_time")
    rb = read_results(out).drop(columns="wall_time")
    pd.testing.assert_frame_equal(ra, rb, check_exact=True)
    assert not ckpt.parent.exists()


def test_example_dem_sweep_is_the_papers_design():
    """examples/sweep_dem.toml: 4 packings per (D, mu_hf-hyd) set, checkpointing."""
    from pathlib import Path
    s = load_sweep(Path(__file__).parents[1] / "examples" / "sweep_dem.toml")
    assert s.engine == "dem_reference" and s.repetitions == 4 and s.checkpoint_every < s.duration
    assert len(s.points) == 9


def test_a_design_of_points_runs_those_points(tmp_path):
    """[[points]]: the runs of a design (a space-filling subset), with the seeds a grid
    of the same points would give; bad designs are refused in one line."""
    design = SWEEP.split("[grid]")[0] + """
[[points]]
"silo.orifice" = 0.011
"mixture.x_hf" = 0.1
[[points]]
"silo.orifice" = 0.012
"mixture.x_hf" = 0.0
"""
    p = tmp_path / "d.toml"
    p.write_text(design)
    sw = load_sweep(p)
    assert sw.points == ({"silo.orifice": 0.011, "mixture.x_hf": 0.1},
                         {"silo.orifice": 0.012, "mixture.x_hf": 0.0})
    grid = load_sweep(_write(tmp_path, SWEEP))
    keys = {grid.point_key(i) for i in range(len(grid.points))}
    assert {sw.point_key(i) for i in range(2)} <= keys     # same points, same keys
    for bad, msg in ((design + '[[points]]\n"silo.orifice" = 0.013\n', "same keys"),
                     (design + '[[points]]\n"silo.orifice" = 0.011\n"mixture.x_hf" = 0.1\n',
                      "the same point twice"),
                     (design + '[grid]\n"silo.orifice" = [0.011]\n', "one of")):
        with pytest.raises(SceneError, match=msg):
            load_sweep(_write(tmp_path, bad))


def _write(tmp_path, text, name="x.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_sweep_params_set_every_run_and_are_part_of_the_sweep(tmp_path, capsys):
    """--params (or sweep.params) gives every run the model's parameters: a faster
    Beverloo constant flows faster; the same directory with other parameters is
    refused, the same parameters continue."""
    p = _write(tmp_path, SWEEP.replace("repetitions = 3", "repetitions = 2"), "s.toml")
    fast = tmp_path / "fast.toml"
    fast.write_text("[flow]\nbeverloo_c = 7.0\n")
    assert main(["sweep", str(p), "--out", str(tmp_path / "a"), "--quiet"]) == 0
    assert main(["sweep", str(p), "--out", str(tmp_path / "b"), "--quiet",
                 "--params", str(fast)]) == 0
    a, b = read_results(tmp_path / "a"), read_results(tmp_path / "b")
    ratio = (b.groupby("point_key")["flow_rate"].mean()
             / a.groupby("point_key")["flow_rate"].mean())
    assert ratio.between(1.8, 2.2).all(), ratio          # W ~ C: twice C, twice W
    assert load_sweep(p, params="paper-magnitudes").base["flow"]["beverloo_c"] == 3.5
    capsys.readouterr()
    assert main(["sweep", str(p), "--out", str(tmp_path / "b"), "--quiet"]) == 2
    assert "error" in capsys.readouterr().err
    assert main(["sweep", str(p), "--out", str(tmp_path / "b"), "--quiet",
                 "--params", str(fast)]) == 0
    assert "nothing to do" in capsys.readouterr().out
    in_file = _write(tmp_path, SWEEP.replace("[sweep]", '[sweep]\nparams = "fast.toml"'),
                     "s2.toml")
    assert load_sweep(in_file).base["flow"]["beverloo_c"] == 7.0
    with pytest.raises(SceneError, match="no-such-set"):
        load_sweep(p, params="no-such-set")


def test_dem_sweep_passes_the_experiments_flush_wait(tmp_path):
    """A DEM sweep that sets release.flush_wait runs the experiment's protocol (a stop
    flushed once it has lasted that long) and writes it into the record; one that does
    not keeps the paper's (no flush wait): a sweep that dropped the key would run every
    record of a relaxing campaign with the paper's protocol, where no clog can end by
    itself."""
    from clogmodel import load_record
    from clogmodel.sweep import _protocol
    base = ('[sweep]\nengine = "dem_reference"\nduration = 0.1\nseed = 1\n'
            '[base]\nsilo = {width = 0.05, orifice = 0.012}\nfill = {grains = 60}\n')
    p = tmp_path / "wait.toml"
    p.write_text(base + 'release = {flush_wait = 8.0}\n')
    run_sweep(load_sweep(p), tmp_path / "wait", progress=False)
    rec = load_record(tmp_path / "wait" / "records" / "00000-000")
    assert rec.meta["params"]["protocol"]["flush_wait"] == 8.0
    assert _protocol({}, {"release.flush_wait": 3}) == {"flush_wait": 3.0}
    assert _protocol({"silo": {"width": 0.1}}, {}) == {}
    p.write_text(base)
    run_sweep(load_sweep(p), tmp_path / "paper", progress=False)
    rec = load_record(tmp_path / "paper" / "records" / "00000-000")
    assert "flush_wait" not in rec.meta["params"]["protocol"]
