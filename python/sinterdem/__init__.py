"""sinterdem: discrete element simulation of powder metallurgy from Python.

Load a pipeline (the RON files of ``sinterdem run``), change fields with the command line's
``--set`` paths, run it, and read the process curves and particle states back as NumPy arrays;
run ensembles and sweeps on local processes or a Dask cluster. See ``docs/python.md``.

    >>> import sinterdem
    >>> p = sinterdem.Pipeline.load("pipelines/nial_hot_pressing.ron").set("phases.1.pressure", 20e6)
    >>> run = p.run(out="recordings/p20", threads=2)
    >>> run.process["relative_density"][-1]
"""
from __future__ import annotations

import csv
import itertools
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Dict, Iterable, List, Mapping, Optional, Sequence

import numpy as np

from . import _native
from ._native import InputError, RunError

__all__ = [
    "InputError",
    "RunError",
    "Pipeline",
    "Run",
    "Particles",
    "sweep",
    "plot_ensemble",
    "read_process_csv",
]


def _ron(value: Any) -> str:
    """A Python value as RON text for a ``--set`` override: numbers, booleans, None, lists and
    tuples; a string is taken as RON text as it is (``"Die(diameter: 1e-4)"``; quote it for a RON
    string: ``'"NiAl"'``)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if value is None:
        return "None"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        v = float(value)
        if not np.isfinite(v):
            raise ValueError(f"{v} is not a finite number")
        return repr(v)
    if isinstance(value, (list, tuple)):
        inner = ", ".join(_ron(v) for v in value)
        return f"[{inner}]" if isinstance(value, list) else f"({inner})"
    if isinstance(value, str):
        return value
    raise TypeError(f"cannot write {type(value).__name__} as RON")


class Pipeline:
    """A pipeline file and the overrides applied to it (the command line's ``--set``).

    Every method validates: bad input raises :class:`InputError` with the file, line, column
    and field. A pipeline is plain data (its path and overrides), so it pickles to worker
    processes and Dask workers.
    """

    def __init__(self, path: os.PathLike | str, overrides: Sequence[str] = ()):
        self.path = str(Path(path).resolve())
        self.overrides: List[str] = list(overrides)

    @classmethod
    def load(cls, path: os.PathLike | str) -> "Pipeline":
        """Read and validate a pipeline file."""
        p = cls(path)
        _native.pipeline_text(p.path, p.overrides)
        return p

    def set(self, path: str, value: Any) -> "Pipeline":
        """A copy with ``path`` (``"phases.1.pressure"``, ``"material.friction"``,
        ``"materials.1.density"``) set to ``value``; validated at once."""
        q = Pipeline(self.path, self.overrides + [f"{path}={_ron(value)}"])
        _native.pipeline_text(q.path, q.overrides)
        return q

    def to_ron(self) -> str:
        """The pipeline's text with the overrides applied."""
        return _native.pipeline_text(self.path, self.overrides)

    def check(self) -> Dict[str, Any]:
        """The resolved run: ``name``, ``particles``, ``materials`` and ``phases`` (each with
        ``dt``, ``critical_dt``, ``stable_dt``, ``mass_scaling``, ``duration``, ``steps``)."""
        return _native.check(self.path, self.overrides)

    @property
    def name(self) -> str:
        """The run's name (the stem of its recordings)."""
        return _native.pipeline_info(self.path, self.overrides)["name"]

    def run(self, out: Optional[os.PathLike | str] = None, threads: int = 1,
            progress: bool = True) -> "Run":
        """Run as ``sinterdem run`` does, writing the recordings into ``out`` (default
        ``recordings/``). The GIL is released while the run goes; Ctrl-C stops it cleanly
        (KeyboardInterrupt, recordings closed). A blow-up raises :class:`RunError`."""
        out = Path(out if out is not None else "recordings").resolve()
        overrides = self.overrides + ["record.csv=true"]
        raw = _native.run(self.path, overrides, str(out), int(threads), bool(progress))
        return Run(self, out, raw)

    def __repr__(self) -> str:
        return f"Pipeline({self.path!r}, overrides={self.overrides!r})"

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Pipeline) and (self.path, self.overrides) == (
            other.path, other.overrides)


@dataclass
class Particles:
    """The particles at one instant, by particle index: ``positions`` (n×3, m), ``radii`` (m),
    ``velocities`` (n×3, m/s), ``angular_velocities`` (n×3, rad/s), ``stress`` (n×3×3, Pa,
    σ_p of eq. 23, tension positive; empty for the end state), ``material`` (ids)."""

    time: float
    step: int
    positions: np.ndarray
    radii: np.ndarray
    velocities: np.ndarray
    angular_velocities: np.ndarray
    stress: np.ndarray
    material: np.ndarray

    @classmethod
    def _from(cls, d: Mapping[str, Any]) -> "Particles":
        f = lambda k: np.frombuffer(d[k], dtype="<f8")
        n = len(f("radii"))
        stress = f("stress")
        return cls(
            time=d["time"],
            step=d["step"],
            positions=f("positions").reshape(n, 3),
            radii=f("radii"),
            velocities=f("velocities").reshape(n, 3),
            angular_velocities=f("angular_velocities").reshape(n, 3),
            stress=stress.reshape(n, 3, 3) if len(stress) else np.zeros((0, 3, 3)),
            material=np.asarray(d["material"], dtype=np.uint16),
        )


def read_process_csv(path: os.PathLike | str) -> Dict[str, np.ndarray]:
    """A run's ``NAME.csv`` as a dict of arrays keyed by its columns (``phase`` as strings, every
    other column as float64, parsed from the shortest round-trip text: the run's bits)."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    header, body = rows[0], rows[1:]
    out: Dict[str, np.ndarray] = {}
    for k, name in enumerate(header):
        col = [r[k] for r in body]
        if name == "phase":
            out[name] = np.array(col, dtype=str)
        else:
            out[name] = np.array([float(c) if c else np.nan for c in col], dtype=np.float64)
    return out


class Run:
    """A finished run: its ``process`` curves, per-phase ``phases`` summary, particle snapshots
    and the recordings in ``out``."""

    def __init__(self, pipeline: Pipeline, out: Path, raw: Mapping[str, Any]):
        self.pipeline = pipeline
        self.out = out
        self.phases: List[Dict[str, Any]] = list(raw["phases"])
        self._snapshots = [Particles._from(s) for s in raw["snapshots"]]
        self._final = Particles._from(raw["final"])
        name = raw["name"]
        self.csv = out / f"{name}.csv"
        #: the process series: a dict of arrays keyed by the CSV's columns
        self.process: Dict[str, np.ndarray] = read_process_csv(self.csv)
        #: every file the run wrote (CSV, MCAP, RRD, plots, report, ParaView series)
        self.paths: List[Path] = sorted(p for p in out.iterdir() if p.name.startswith(name))

    def process_frame(self):
        """The process series as a pandas DataFrame (needs pandas)."""
        import pandas as pd

        return pd.DataFrame(self.process)

    @property
    def snapshot_times(self) -> np.ndarray:
        """Process times of the particle snapshots, s."""
        return np.array([s.time for s in self._snapshots])

    def particles(self, time: float) -> Particles:
        """The particle snapshot nearest to process time ``time`` (s); snapshots are taken every
        ``record.particles_every``."""
        if not self._snapshots:
            raise ValueError("the run took no particle snapshot")
        k = int(np.argmin(np.abs(self.snapshot_times - time)))
        return self._snapshots[k]

    def final_packing(self) -> Particles:
        """The particles at the end of the run (no stresses)."""
        return self._final

    def __repr__(self) -> str:
        return f"Run({self.pipeline!r}, out={str(self.out)!r}, {len(self.phases)} phases)"


def _sweep_task(path: str, overrides: List[str], out: str, threads: int) -> Dict[str, Any]:
    """One run of a sweep, in a worker: its process columns (plain lists, cheap to pickle)."""
    run = Pipeline(path, overrides).run(out=out, threads=threads, progress=False)
    return {k: v.tolist() for k, v in run.process.items()}


def sweep(pipeline: Pipeline, vary: Optional[Mapping[str, Iterable[Any]]] = None,
          seeds: Iterable[Optional[int]] = (None,), client=None,
          out: Optional[os.PathLike | str] = None, max_workers: Optional[int] = None,
          threads: int = 1):
    """Run every combination of the ``vary`` values (``{"phases.1.pressure": [20e6, 30e6]}``)
    and ``seeds`` (None keeps the pipeline's), and return one tidy pandas DataFrame: a column per
    varied field, ``seed``, and the process columns, one row a sample.

    With ``client=None`` the runs go to local processes (``max_workers`` of them); with a
    ``dask.distributed.Client`` each run is a task on that cluster. A run gives the same bits
    wherever it runs (the same as ``sinterdem run`` of the same pipeline and seed). Recordings go
    to ``out`` (default ``recordings/sweep``), one folder a run.
    """
    import pandas as pd

    vary = dict(vary or {})
    names = list(vary)
    seeds = list(seeds)
    base_seed = None
    if any(s is None for s in seeds):
        base_seed = int(_seed_of(pipeline))
    out = Path(out if out is not None else "recordings/sweep").resolve()
    jobs = []
    for k, (values, seed) in enumerate(itertools.product(itertools.product(*vary.values()), seeds)):
        q = pipeline
        for name, v in zip(names, values):
            q = q.set(name, v)
        if seed is not None:
            q = q.set("seed", int(seed))
        jobs.append((values, base_seed if seed is None else int(seed), q, str(out / f"run_{k:04d}")))
    args = [(q.path, q.overrides, o, threads) for (_, _, q, o) in jobs]
    if client is not None:
        futures = client.map(_sweep_task, *zip(*args), pure=False)
        results = client.gather(futures)
    else:
        import concurrent.futures as cf
        import multiprocessing as mp

        with cf.ProcessPoolExecutor(max_workers=max_workers,
                                    mp_context=mp.get_context("spawn")) as pool:
            results = list(pool.map(_sweep_task, *zip(*args)))
    frames = []
    for (values, seed, _, _), cols in zip(jobs, results):
        f = pd.DataFrame(cols)
        for name, v in reversed(list(zip(names, values))):
            f.insert(0, name, [v] * len(f))
        f.insert(len(names), "seed", seed)
        frames.append(f)
    return pd.concat(frames, ignore_index=True)


def _seed_of(pipeline: Pipeline) -> int:
    """The seed the pipeline runs with."""
    return int(_native.pipeline_info(pipeline.path, pipeline.overrides)["seed"])


def _aligned(g, q):
    """The samples of one group of an ensemble, sample k of every seed together: the seeds'
    time steps differ (their smallest particles do), so their sample times differ in the last
    digits, while every seed records the same samples of the timed phases. The filling (at
    process time 0, of a length that depends on the packing) is left out. Returns the mean time
    of each sample and the grouped values of ``q``."""
    rows = g[g["phase"] != "filling"] if "phase" in g.columns else g
    if "seed" in rows.columns:
        k = rows.groupby("seed").cumcount()
        n = rows.groupby("seed").size().min()
    else:
        k = rows.groupby(np.zeros(len(rows))).cumcount()
        n = len(rows)
    rows = rows.assign(_k=k.to_numpy())
    rows = rows[rows["_k"] < n]
    stats = rows.groupby("_k")
    return stats["time"].mean().to_numpy(), stats[q]


def plot_ensemble(frame, quantities: Sequence[str] = ("relative_density", "stress_axial",
                                                        "stress_radial"),
                  by: Optional[Sequence[str]] = None, band: Any = "minmax",
                  path: Optional[os.PathLike | str] = None):
    """Mean and a band across seeds of each quantity against process time, one panel a
    quantity, one curve a combination of the ``by`` columns (default: every column before
    ``seed``). ``band`` is ``"minmax"`` or a quantile q (the band from q to 1 − q). Stresses are
    drawn in MPa; the filling (at process time 0) is left out. Writes ``path`` (PNG, SVG, …)
    when given; returns the matplotlib figure."""
    import matplotlib

    if path is not None:
        matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    cols = list(frame.columns)
    if by is None:
        by = cols[: cols.index("seed")] if "seed" in cols else []
    groups = [((), frame)] if not by else list(frame.groupby(list(by)))
    fig, axes = plt.subplots(len(quantities), 1, figsize=(7, 2.6 * len(quantities)), sharex=True,
                             squeeze=False)
    for ax, q in zip(axes[:, 0], quantities):
        scale = 1e-6 if q.startswith("stress") or q.endswith("stress") else 1.0
        for key, g in groups:
            t, stats = _aligned(g, q)
            mean = stats.mean() * scale
            if band == "minmax":
                lo, hi = stats.min() * scale, stats.max() * scale
            else:
                lo, hi = stats.quantile(float(band)) * scale, stats.quantile(1 - float(band)) * scale
            keys = key if isinstance(key, tuple) else (key,)
            label = ", ".join(f"{b} = {v:g}" if isinstance(v, float) else f"{b} = {v}"
                              for b, v in zip(by, keys))
            line, = ax.plot(t, mean.values, label=label or None)
            ax.fill_between(t, lo.values, hi.values, color=line.get_color(), alpha=0.25)
        ax.set_ylabel(q + (" [MPa]" if scale != 1.0 else ""))
        if by:
            ax.legend(fontsize="small")
    axes[-1, 0].set_xlabel("process time [s]")
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=110)
    return fig
