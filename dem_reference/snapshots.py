"""Particle snapshots people can look at: VTK for ParaView, LAMMPS/LIGGGHTS dumps for
OVITO, and a PNG of the silo coloured by species (like the paper's Fig. 1).

A snapshot is a plain dict of arrays: ``t`` [s], ``id``, ``species`` (codes, 0 soft /
1 hard), ``x`` [m] (n, 3), ``v`` [m/s] (n, 3), ``radius`` [m], optionally ``f`` [N]
(n, 3) and ``pressure`` [Pa] (per grain). :func:`write_snapshot` writes it as
``snap_STEP.npz`` (the lossless copy :func:`read_snapshot` reads back) and, on request,
``snap_STEP.vtu`` (VTK unstructured grid of vertices, through meshio) and
``snap_STEP.dump`` (LAMMPS text dump: ITEM: TIMESTEP / NUMBER OF ATOMS / BOX BOUNDS /
ATOMS id type x y z vx vy vz radius ...).
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np

__all__ = ["write_snapshot", "read_snapshot", "render_png", "list_snapshots"]


def _atomic(path: Path, write) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    write(tmp)
    os.replace(tmp, path)


def write_snapshot(directory, step: int, snap: dict, box, formats=("npz",)) -> list[Path]:
    """Write one snapshot in the given formats ("npz", "vtk", "dump"); ``box`` is
    ((xlo, xhi), (ylo, yhi), (zlo, zhi)) [m]. Returns the paths written."""
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    x = np.asarray(snap["x"], float)
    n = x.shape[0]
    for key in ("id", "species", "radius"):
        if np.asarray(snap[key]).shape[0] != n:
            raise ValueError(f"snapshot {key}: {np.asarray(snap[key]).shape[0]} entries for "
                             f"{n} grains")
    out = []
    stem = f"snap_{step:09d}"
    if "npz" in formats:
        p = d / f"{stem}.npz"

        def w(tmp):
            with open(tmp, "wb") as f:
                np.savez_compressed(f, **{k: np.asarray(v) for k, v in snap.items()},
                                    step=step, box=np.asarray(box, float))
        _atomic(p, w)
        out.append(p)
    if "vtk" in formats:
        import meshio
        point_data = {"radius": np.asarray(snap["radius"], float),
                      "species": np.asarray(snap["species"], np.int32),
                      "id": np.asarray(snap["id"], np.int64),
                      "velocity": np.asarray(snap["v"], float)}
        if "f" in snap:
            point_data["force"] = np.asarray(snap["f"], float)
        if "pressure" in snap:
            point_data["pressure"] = np.asarray(snap["pressure"], float)
        mesh = meshio.Mesh(x, [("vertex", np.arange(n).reshape(-1, 1))], point_data=point_data)
        p = d / f"{stem}.vtu"
        _atomic(p, lambda tmp: meshio.write(tmp, mesh, file_format="vtu"))
        out.append(p)
    if "dump" in formats:
        p = d / f"{stem}.dump"
        cols = ["id", "type", "x", "y", "z", "vx", "vy", "vz", "radius"]
        data = [np.asarray(snap["id"]), np.asarray(snap["species"]) + 1, x[:, 0], x[:, 1],
                x[:, 2], snap["v"][:, 0], snap["v"][:, 1], snap["v"][:, 2], snap["radius"]]
        if "f" in snap:
            cols += ["fx", "fy", "fz"]
            data += [snap["f"][:, 0], snap["f"][:, 1], snap["f"][:, 2]]
        if "pressure" in snap:
            cols.append("pressure")
            data.append(snap["pressure"])
        table = np.column_stack([np.asarray(c, float) for c in data])

        def w(tmp):
            with open(tmp, "w") as f:
                f.write(f"ITEM: TIMESTEP\n{step}\nITEM: NUMBER OF ATOMS\n{n}\n"
                        "ITEM: BOX BOUNDS ff ff ff\n")
                for lo, hi in box:
                    f.write(f"{lo:.9g} {hi:.9g}\n")
                f.write("ITEM: ATOMS " + " ".join(cols) + "\n")
                fmt = ["%d", "%d"] + ["%.9g"] * (len(cols) - 2)
                np.savetxt(f, table, fmt=fmt)
        _atomic(p, w)
        out.append(p)
    return out


def read_snapshot(path) -> dict:
    """A snapshot written as npz (arrays, plus ``step`` and ``box``); a file that is
    not one (truncated, damaged) raises a one-line SceneError naming it."""
    from clogmodel.scene import SceneError
    try:
        with np.load(path, allow_pickle=False) as z:
            out = {k: z[k] for k in z.files}
        out["step"] = int(out["step"])
        for k in ("t", "x", "radius", "species"):
            out[k]
    except Exception as e:   # zipfile, OSError, ValueError, KeyError: not a snapshot
        raise SceneError(f"snapshot {str(path)!r}: unreadable, truncated or not a snapshot "
                         f"({type(e).__name__}: {' '.join(str(e).split())})") from None
    return out


def list_snapshots(run_dir) -> list[Path]:
    """The npz snapshots of a run directory (``RUNDIR/snapshots/``), in time order."""
    return sorted((Path(run_dir) / "snapshots").glob("snap_*.npz"))


def render_png(snap: dict, path, *, width: float | None = None, height: float | None = None,
               orifice: float | None = None, title: str = "") -> Path:
    """The silo seen through the front plate: grains as circles of their radius,
    soft light, hard dark (like the paper's Fig. 1). Sizes [m]."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import EllipseCollection

    x = np.asarray(snap["x"])
    r = np.asarray(snap["radius"])
    sp = np.asarray(snap["species"])
    (xlo, xhi), _, _ = np.asarray(snap["box"]) if "box" in snap else ((0, width), None, None)
    W = width or (xhi - xlo)
    H = height or max(float((x[:, 1] + r).max()) if len(x) else 0.1, 0.05) * 1.05
    fig_w = 6.0
    fig, ax = plt.subplots(figsize=(fig_w, max(2.0, fig_w * H / W)), constrained_layout=True)
    colors = np.where(sp[:, None] == 1, [[0.15, 0.15, 0.2, 1]], [[0.98, 0.8, 0.3, 1]])
    ec = EllipseCollection(2 * r, 2 * r, np.zeros_like(r), units="xy", offsets=x[:, :2],
                           offset_transform=ax.transData, facecolors=colors,
                           edgecolors="0.4", linewidths=0.2)
    ax.add_collection(ec)
    ax.set_xlim(0, W)
    ax.set_ylim(-4 * float(r.max()) if len(r) else -0.02, H)
    ax.set_aspect("equal")
    if orifice:
        ax.plot([0, (W - orifice) / 2], [0, 0], "k-", lw=2)
        ax.plot([(W + orifice) / 2, W], [0, 0], "k-", lw=2)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    n_hard = int((sp == 1).sum())
    ax.set_title(title or f"t = {float(snap.get('t', 0)):.3f} s: {len(x)} grains, "
                 f"{n_hard} hard (dark)", fontsize=9)
    path = Path(path)
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path
