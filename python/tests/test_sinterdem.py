"""The Python API on the small die of tests/pipelines: loading and overrides, the resolved run,
a run's curves and particles, errors with their fields, Ctrl-C, sweeps on local processes and on
a Dask LocalCluster against the command line's CSVs, and the ensemble plot."""
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import sinterdem

ROOT = Path(__file__).resolve().parents[2]
SMALL = ROOT / "tests" / "pipelines" / "small_die.ron"
# a short variant: the fill, a 5 s compaction and a 2 s unloading
SHORT = [("phases.1.duration", 5.0), ("phases.2.duration", 0.0), ("phases.3.duration", 2.0),
         ("record.plots", False)]


def short(p=None):
    p = p or sinterdem.Pipeline.load(SMALL)
    for k, v in SHORT:
        p = p.set(k, v)
    return p


def cli():
    """The command-line binary the cargo tests built (CI sets SINTERDEM_BIN)."""
    b = os.environ.get("SINTERDEM_BIN")
    if b is None:
        target = os.environ.get("CARGO_TARGET_DIR", str(ROOT / "target"))
        b = os.path.join(target, "release", "sinterdem")
    if not os.path.exists(b):
        pytest.fail(f"no sinterdem binary at {b}: build it with cargo build --release")
    return b


def test_a_pipeline_loads_takes_overrides_and_writes_them_into_its_ron():
    p = sinterdem.Pipeline.load(SMALL).set("phases.1.pressure", 20e6).set("seed", 11)
    text = p.to_ron()
    assert "20000000.0" in text and "seed: 11" in text
    info = p.check()
    assert info["name"] == "small_die" and info["particles"] == 300
    assert [ph["name"] for ph in info["phases"]] == ["filling", "compaction", "compaction",
                                                     "unloading"]
    assert all(ph["dt"] <= ph["critical_dt"] for ph in info["phases"])


def test_bad_input_raises_input_error_with_file_line_column_and_field(tmp_path):
    with pytest.raises(sinterdem.InputError) as e:
        sinterdem.Pipeline.load(SMALL).set("material.density", -1.0)
    assert e.value.field == "material.density"
    assert e.value.line > 0 and e.value.column > 0
    assert e.value.file.endswith("small_die.ron")
    bad = tmp_path / "bad.ron"
    bad.write_text(SMALL.read_text().replace("count: 300", "count: -3"))
    with pytest.raises(sinterdem.InputError) as e:
        sinterdem.Pipeline.load(bad)
    assert "bad.ron" in str(e.value)


def test_a_run_gives_the_process_curves_phases_and_particles(tmp_path):
    run = short().run(out=tmp_path, threads=2, progress=False)
    rho = run.process["relative_density"]
    assert rho.dtype == np.float64 and len(rho) == len(run.process["time"]) > 5
    assert set(run.process["phase"]) == {"filling", "compaction", "unloading"}
    assert [p["name"] for p in run.phases] == ["filling", "compaction", "compaction", "unloading"]
    assert 0.5 < run.phases[1]["relative_density"] < 0.7
    snap = run.particles(run.snapshot_times[-1])
    assert snap.positions.shape == (300, 3) and snap.stress.shape == (300, 3, 3)
    assert np.all(snap.radii >= 6e-6) and np.all(snap.radii <= 10e-6)
    end = run.final_packing()
    assert end.positions.shape == (300, 3) and np.all(end.material == 0)
    assert run.csv in run.paths
    frame = run.process_frame()
    assert list(frame.columns)[:3] == ["time", "step", "phase"]


def test_a_blow_up_raises_run_error(tmp_path):
    # two spheres placed one inside the other: the first record finds an overlap beyond a radius
    text = SMALL.read_text().replace(
        "powder: Powder(count: 300, radius: Uniform(min: 6.0e-6, max: 10.0e-6))",
        "powder: Particles([(0.0, 0.0, 1.0e-5, 8.0e-6), (1.0e-7, 0.0, 1.0e-5, 8.0e-6)])")
    text = text.replace("Filling(method: Pour),", "")
    path = tmp_path / "blow_up.ron"
    path.write_text(text)
    with pytest.raises(sinterdem.RunError) as e:
        sinterdem.Pipeline.load(path).run(out=tmp_path / "out", progress=False)
    assert "particle" in str(e.value)


def test_ctrl_c_stops_a_run_with_keyboard_interrupt_and_closes_the_recordings(tmp_path):
    # a shell that starts a job in the background has it ignore SIGINT, and Python then keeps
    # ignoring it: the child restores Python's own handler, as an interactive session has it
    script = f"""
import signal, sinterdem, sys
signal.signal(signal.SIGINT, signal.default_int_handler)
p = sinterdem.Pipeline.load({str(SMALL)!r}).set("phases.1.duration", 2000.0)
try:
    p.run(out={str(tmp_path)!r}, progress=False)
except KeyboardInterrupt:
    print("interrupted")
    sys.exit(0)
print("finished")
"""
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    csv = tmp_path / "small_die.csv"
    deadline = time.time() + 120
    while not (csv.exists() and csv.stat().st_size > 2000) and time.time() < deadline:
        time.sleep(0.2)
    proc.send_signal(signal.SIGINT)
    out, _ = proc.communicate(timeout=60)
    assert out.strip() == "interrupted"
    rows = sinterdem.read_process_csv(csv)
    assert len(rows["time"]) > 1


def _cli_csv(pipeline, out):
    args = [cli(), "run", pipeline.path, "--quiet", "--threads", "1", "--out", str(out)]
    for o in pipeline.overrides:
        args += ["--set", o]
    subprocess.run(args, check=True)
    return sinterdem.read_process_csv(Path(out) / "small_die.csv")


def _assert_frame_is_the_clis(frame, base, tmp_path):
    for (pressure, seed), g in frame.groupby(["phases.1.pressure", "seed"]):
        q = base.set("phases.1.pressure", pressure).set("seed", int(seed))
        ref = _cli_csv(q, tmp_path / f"cli_{pressure}_{seed}")
        assert len(g) == len(ref["time"])
        for col in ["time", "relative_density", "stress_axial", "stress_radial", "coordination"]:
            assert np.array_equal(g[col].to_numpy(), ref[col]), col


def test_a_sweep_on_local_processes_gives_the_clis_bits(tmp_path):
    base = short()
    frame = sinterdem.sweep(base, vary={"phases.1.pressure": [20e6, 30e6]}, seeds=[1, 2],
                            out=tmp_path / "sweep", max_workers=2)
    assert list(frame.columns)[:2] == ["phases.1.pressure", "seed"]
    assert len(frame.groupby(["phases.1.pressure", "seed"])) == 4
    _assert_frame_is_the_clis(frame, base, tmp_path)


def test_a_sweep_on_a_dask_local_cluster_gives_the_clis_bits(tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    base = short()
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        frame = sinterdem.sweep(base, vary={"phases.1.pressure": [20e6, 30e6]}, seeds=[1, 2],
                                client=client, out=tmp_path / "sweep")
    _assert_frame_is_the_clis(frame, base, tmp_path)
    png = tmp_path / "band.png"
    sinterdem.plot_ensemble(frame, path=png)
    assert png.stat().st_size > 10_000
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_pipeline_names_its_run_and_mixed_materials_take_their_index_paths():
    mixed = sinterdem.Pipeline.load(ROOT / "tests" / "pipelines" / "small_mixture.ron")
    assert mixed.name == "small_mixture"
    assert mixed.check()["materials"] == ["NiAl", "Al2O3"]
    assert "friction: 0.25" in mixed.set("materials.1.friction", 0.25).to_ron()


def test_a_sweep_over_the_pipelines_own_seed_labels_its_rows_with_that_seed(tmp_path):
    # small_die.ron sets seed 7; a description mentioning another "seed: 3" must not fool it
    frame = sinterdem.sweep(short().set("description", '"seed: 3"'), out=tmp_path / "own",
                            max_workers=1)
    assert set(frame["seed"]) == {7}


def test_a_press_and_sinter_run_reads_back_with_the_free_compacts_columns(tmp_path):
    # pressed, unloaded and ejected: the rows after the ejection have the header's width and
    # the free compact's own extent, core density and fields
    p = sinterdem.Pipeline.load(ROOT / "tests" / "pipelines" / "small_press_and_sinter.ron")
    p = p.set("material.plasticity", 0.5).set("record.plots", False)
    p = p.set("phases", "[Filling(method: Pour), Compaction(duration: 20.0, pressure: 30.0e6), "
              "Unloading(duration: 10.0, pressure: 0.0), Ejection(duration: 5.0)]")
    run = p.run(out=tmp_path, threads=2, progress=False)
    ejected = run.process["phase"] == "ejection"
    assert ejected.any()
    for column in ["specimen_height", "specimen_diameter", "core_density", "layer0_density"]:
        values = run.process[column][ejected]
        assert np.all(np.isfinite(values)) and np.all(values > 0), column
    assert np.all(run.process["height"][ejected] == 0.0)  # no punch
    assert 0.45 < run.process["core_density"][-1] < 0.75
