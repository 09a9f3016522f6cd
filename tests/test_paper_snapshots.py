"""Fig. 7 and Fig. 9 from DEM snapshots: the arch traced in a snapshot, the tables made
from a run's snapshots, and the figures drawing them (or saying that there are none)."""
import numpy as np
import pandas as pd
import pytest

import paper.figures_dem as FD
from paper.data import snapshot_arch, snapshot_tables

R = 0.003                                       # [m] grain radius (d = 6 mm)
XL, XR = -0.0055, 0.0055                        # an 11 mm slit centred on 0

# a four-grain arch: on the plate left of the slit, two central, on the plate right,
# each touching the next (centre distance 6 mm); a grain above touching one of them
ARCH = [(-0.008, 0.003), (-0.0032, 0.0066), (0.0028, 0.0066), (0.0076, 0.003)]
ABOVE = [(-0.0032, 0.0126), (0.012, 0.003), (0.0, 0.02)]


def _xy(points):
    p = np.asarray(points, float)
    return p[:, 0], p[:, 1], np.full(len(p), R)


def test_snapshot_arch_traces_the_chain_left_to_right():
    x, y, r = _xy(ARCH + ABOVE)
    assert snapshot_arch(x, y, r, XL, XR) == [0, 1, 2, 3]
    # a gap in the chain: no arch
    x, y, r = _xy([ARCH[0], ARCH[1], (0.0034, 0.0066), ARCH[3]] + ABOVE)
    assert snapshot_arch(x, y, r, XL, XR) == []
    # order does not matter
    pts = ABOVE + ARCH[::-1]
    x, y, r = _xy(pts)
    assert [pts[i] for i in snapshot_arch(x, y, r, XL, XR)] == ARCH


def test_snapshot_tables_from_a_run(tmp_path):
    """The strip above the orifice of every snapshot, and the snapshot in the middle of
    a stop with its arch flagged."""
    from clogmodel import Scene, Silo, simulate
    from dem_reference.snapshots import write_snapshot
    rec = simulate(Scene(silo=Silo(orifice=0.011), x_hf=0.1), seed=1)
    c = rec.clogs
    k = int(c.index[(c["arch_size"] > 0) & (c["duration"] >= 1.0)][0])
    t0, dur = float(c.loc[k, "start"]), float(c.loc[k, "duration"])
    W = rec.scene.silo.width
    pts = [(W / 2 + px, py) for px, py in ARCH + ABOVE]
    X = np.array([(px, py, 0.003) for px, py in pts])
    times = [t0 - 0.5, t0 + 0.5 * min(dur, 1.0), t0 + dur + 5]
    for i, t in enumerate(times):
        write_snapshot(tmp_path / "snapshots", i, {
            "t": t, "id": np.arange(len(pts)), "species": np.array([1, 0, 0, 1, 0, 0, 1]),
            "x": X, "v": np.zeros_like(X), "radius": np.full(len(pts), R)},
            ((0, W), (0, 0.8), (0, 0.00612)))
    strips, pics = snapshot_tables(tmp_path, rec, "run")
    st = pd.concat(strips)
    assert sorted(st["t"].unique()) == pytest.approx(sorted(times))
    # the strip |x - centre| < d/2 = 3 mm: the grains at x = 0 and 2.8 mm, not -3.2 mm
    assert set(np.round(st["y"], 6)) == {0.0066, 0.02}
    assert len(st) == 2 * len(times)
    got = [p for p in pics if int(p["clog"].iloc[0]) == k]
    assert len(got) == 1
    p = got[0]
    assert p["t"].iloc[0] == pytest.approx(times[1])
    assert p["in_arch"].sum() == 4
    np.testing.assert_allclose(np.sort(p.loc[p["in_arch"], "x"]), sorted(a[0] for a in ARCH))


def _tables():
    t = np.repeat(np.arange(0, 3, 0.05), 5)
    st = pd.DataFrame({"run": "r", "t": t, "y": np.tile(np.linspace(0.01, 0.1, 5), 60),
                       "species": np.tile([0, 0, 1, 0, 0], 60), "v": 0.01})
    clogs = pd.DataFrame({"run": ["r"], "start": [1.0], "end": [2.2], "significant": [True],
                          "arch_size": [4]})
    summ = pd.DataFrame({"run": ["r"], "D": [0.011], "x_hf": [0.1], "mu": [0.2],
                         "grains": [600], "width": [0.1], "t_end": [3.0], "seed": [1]})
    pics = pd.DataFrame({"run": "r", "clog": 0, "t": 1.5, "x": [a[0] for a in ARCH + ABOVE],
                         "y": [a[1] for a in ARCH + ABOVE], "radius": R,
                         "species": [1, 0, 0, 1, 0, 0, 1],
                         "in_arch": [True] * 4 + [False] * 3, "arch_size": 4, "D": 0.011})
    return {"dem_spacetime": st, "dem_clogs": clogs, "dem_summary": summ, "dem_arch_pics": pics}


def test_fig07_and_fig09_draw_the_snapshots(tmp_path, monkeypatch):
    caught = {}
    saved = FD.save_figure
    monkeypatch.setattr(FD, "save_figure", lambda fig, p: caught.setdefault(p.stem, fig)
                        and saved(fig, p))
    t = _tables()
    FD.dem07(t, tmp_path / "f7.png")
    FD.dem09(t, tmp_path / "f9.png")
    ax = caught["f7"].axes[0]
    pts = np.concatenate([c.get_offsets() for c in ax.collections])
    assert len(pts) == len(t["dem_spacetime"])               # every grain of every strip
    np.testing.assert_allclose(np.sort(pts[:, 1]), np.sort(t["dem_spacetime"]["y"] * 100))
    spans = [p for p in ax.patches]
    assert len(spans) == 1                                    # the one stop, shaded
    circles = [p for p in caught["f9"].axes[0].patches if hasattr(p, "get_radius")]
    assert len(circles) == 7
    outlined = [c for c in circles if c.get_linewidth() > 1]
    assert sorted(c.center[0] for c in outlined) == pytest.approx(
        sorted(a[0] * 1e3 for a in ARCH))


def test_without_snapshots_the_figures_say_so(tmp_path, monkeypatch):
    caught = {}
    saved = FD.save_figure
    monkeypatch.setattr(FD, "save_figure", lambda fig, p: caught.setdefault(p.stem, fig)
                        and saved(fig, p))
    FD.dem07({}, tmp_path / "f7.png")
    FD.dem09({}, tmp_path / "f9.png")
    for f in caught.values():
        texts = " ".join(t.get_text() for ax in f.axes for t in ax.texts)
        assert "--snapshot-every" in texts
