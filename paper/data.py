"""The data behind each figure of the paper's counterpart, produced once and cached.

Figures never simulate: :func:`produce` runs the reduced model over the conditions
each figure needs (and loads DEM records given by the user), writes the records'
derived tables to ``DIR/data/*.parquet`` with a ``manifest.json`` that says how they
were made, and later calls with the same settings load them back.
"""
from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from clogmodel import Scene, Silo, analysis as A, default_params, derive_seeds, simulate_many
from clogmodel.config import load_scene_file

__all__ = ["Settings", "produce", "ORIFICES", "MIXTURES"]

ORIFICES = (0.011, 0.012, 0.013)       # [m], Fig. 4a, 10
MIXTURES = (0.0, 0.05, 0.10)           # x_hf, Fig. 4b, 5
FLOW_ORIFICES = (0.0105, 0.011, 0.0115, 0.012, 0.0125, 0.013)  # [m], Fig. 5b/c


@dataclass(frozen=True)
class Settings:
    """How the data are made: seeds per condition, the sweep seed, an optional
    parameter file (e.g. from ``clog calibrate``) and DEM record directories."""
    seeds: int = 16
    seed: int = 2021
    params_file: str | None = None
    dem_runs: tuple = ()

    def key(self) -> str:
        return hashlib.sha256(json.dumps(asdict(self), sort_keys=True).encode()).hexdigest()[:16]


def _params(settings: Settings):
    if settings.params_file:
        return load_scene_file(None, (), settings.params_file)[1]
    return default_params()


def _runs(settings, D, x, tag):
    seeds = derive_seeds(settings.seed + hash_tag(tag), settings.seeds)
    return simulate_many(Scene(silo=Silo(orifice=D), x_hf=x), seeds, _params(settings),
                         progress=False)


def hash_tag(tag: str) -> int:
    return int(hashlib.sha256(tag.encode()).hexdigest()[:8], 16)


def _pressure_table(settings):
    from clogmodel.physics import orifice_pressure
    p = _params(settings)
    rows = []
    for x in (0.0, 0.10):
        scene = Scene(x_hf=x)
        h = np.linspace(0, scene.initial_fill_height, 80)
        for hh, P in zip(h, orifice_pressure(scene, p.pressure, h)):
            rows.append({"x_hf": x, "h": hh, "P": P})
    return pd.DataFrame(rows)


def produce(out_dir, settings: Settings = Settings(), progress: bool = True) -> dict:
    """Make (or load) every table the figures read; returns {name: DataFrame}."""
    from tqdm.auto import tqdm
    data_dir = Path(out_dir) / "data"
    manifest = data_dir / "manifest.json"
    if manifest.exists() and json.loads(manifest.read_text()).get("key") == settings.key():
        return {p.stem: pd.read_parquet(p) for p in data_dir.glob("*.parquet")}
    data_dir.mkdir(parents=True, exist_ok=True)
    tables: dict[str, list] = {k: [] for k in (
        "mass", "summary", "avalanches", "flow_h", "flow_near", "clogs", "passing")}
    conditions = sorted({(D, 0.05) for D in ORIFICES} | {(0.0115, x) for x in MIXTURES}
                        | {(D, x) for D in ORIFICES for x in (0.05, 0.10)}
                        | {(D, x) for D in FLOW_ORIFICES for x in MIXTURES})
    for D, x in tqdm(conditions, desc="paper data", unit="condition", disable=not progress):
        recs = _runs(settings, D, x, f"{D:.5f}-{x:.3f}")
        tag = {"D": D, "x_hf": x}
        for i, r in enumerate(recs):
            s = A.summary(r)
            tables["summary"].append({**tag, "run": i, **{k: v for k, v in s.items()
                                                            if not isinstance(v, tuple)}})
            sizes = A.avalanche_sizes(r)
            tables["avalanches"].append(pd.DataFrame({**tag, "run": i, "size": sizes}))
            fh = A.flow_rate_vs_height(r, bin_width=0.05)
            tables["flow_h"].append(fh.assign(**tag, run=i))
            tables["flow_near"].append(A.flow_rate_vs_hard_near(r, min_height=0.375).assign(
                **tag, run=i, band="h > 37.5 cm"))
            tables["flow_near"].append(A.flow_rate_vs_hard_near(r, max_height=0.375).assign(
                **tag, run=i, band="h < 37.5 cm"))
            c = r.clogs.drop(columns=["arch"]).assign(**tag, run=i)
            c["significant"] = (c["duration"] >= 1.0) | (c["ended"] != "released")
            tables["clogs"].append(c)
            if i == 0:
                tr = A.trimmed_mass_curve(r)
                step = max(1, len(tr) // 1500)
                tables["mass"].append(tr.iloc[::step].assign(**tag))
                pt = A.passing_times(r)
                tables["passing"].append(pd.DataFrame({**tag, "dt": pt}))
    out = {}
    for name, parts in tables.items():
        frames = [p if isinstance(p, pd.DataFrame) else pd.DataFrame([p]) for p in parts]
        df = pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()
        for col in df.columns:
            if isinstance(df[col].dtype, pd.CategoricalDtype):
                df[col] = df[col].astype(str)
        out[name] = df
    out["pressure"] = _pressure_table(settings)
    out["dem_summary"] = _dem_tables(settings)
    for name, df in out.items():
        df.to_parquet(data_dir / f"{name}.parquet", index=False)
    manifest.write_text(json.dumps({"key": settings.key(), "settings": asdict(settings),
                                    "engine": "clogmodel", "params": _params(settings).to_dict()},
                                   indent=1, default=str))
    return out


def _dem_tables(settings) -> pd.DataFrame:
    """Summaries of the DEM records the user passed (empty if none)."""
    from clogmodel import load_record
    rows = []
    for d in settings.dem_runs:
        r = load_record(d)
        s = A.summary(r)
        rows.append({"run": str(d), "engine": r.engine,
                     **{k: v for k, v in s.items() if not isinstance(v, tuple)},
                     "max_overlap": r.meta.get("max_overlap", np.nan),
                     "D": r.scene.silo.orifice, "x_hf": r.scene.x_hf})
    return pd.DataFrame(rows)
