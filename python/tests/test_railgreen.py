"""The Python package against the command line and the Rust library.

Needs the `railgreen` CLI: RAILGREEN_CLI, or it is built here with cargo
(`cargo build -p railgreen --profile test`, what `cargo test --workspace`
builds anyway).
"""

import csv
import os
import subprocess
import threading
from pathlib import Path

import numpy as np
import pytest

import railgreen

ROOT = Path(__file__).resolve().parents[2]
# The small scenario of the CLI tests: built in well under a second.
TINY = dict(samples_per_period=16, phases=2, memory_s=0.002, points_per_bay=8)


@pytest.fixture(scope="session")
def cli():
    path = os.environ.get("RAILGREEN_CLI")
    if path:
        return path
    subprocess.run(
        ["cargo", "build", "-q", "-p", "railgreen", "--profile", "test"],
        cwd=ROOT,
        check=True,
    )
    return str(ROOT / "target" / "debug" / "railgreen")


@pytest.fixture(scope="session")
def paper():
    return railgreen.Track.preset("paper")


@pytest.fixture(scope="session")
def tiny(paper):
    return railgreen.precompute(paper, 20.0, [0.0, 1.8], progress=False, **TINY)


def read_csv(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


# --- tracks -------------------------------------------------------------------


def test_track_parameters_read_as_attributes(paper):
    d = paper.to_dict()
    assert paper.rail.E == d["rail"]["E"] > 1e11
    assert paper.support.d == paper.sleeper_bay_m == d["support"]["d"]
    assert isinstance(paper.rail, railgreen.Params)
    assert "E" in dir(paper.rail)
    with pytest.raises(AttributeError, match="no parameter `nope`"):
        paper.rail.nope


def test_track_toml_round_trips_as_text_and_as_file(paper, tmp_path):
    text = paper.to_toml()
    assert railgreen.Track.from_toml(text) == paper
    f = tmp_path / "track.toml"
    f.write_text(text)
    assert railgreen.Track.from_toml(f) == paper
    assert railgreen.Track.from_toml(str(f)) == paper


def test_bad_tracks_are_config_errors_naming_the_field(paper):
    with pytest.raises(railgreen.ConfigError, match="unknown track preset `nope`"):
        railgreen.Track.preset("nope")
    with pytest.raises(railgreen.ConfigError, match="rail.E"):
        paper.replace({"rail.E": -1.0})
    with pytest.raises(railgreen.ConfigError, match="no such track parameter"):
        paper.replace({"rail.nope": 1.0})
    with pytest.raises(railgreen.ConfigError, match="malformed track file"):
        railgreen.Track.from_toml("rail = 3")
    with pytest.raises(railgreen.ConfigError, match="neither a readable file nor TOML"):
        railgreen.Track.from_toml("/no/such/file.toml")
    assert issubclass(railgreen.ConfigError, ValueError)
    stiffer = paper.replace({"rail.E": 2.2e11})
    assert stiffer.rail.E == 2.2e11 and paper.rail.E != 2.2e11


# --- receptances and track properties ----------------------------------------


def test_receptance_is_the_cli_csv(paper, cli, tmp_path):
    out = tmp_path / "g.csv"
    subprocess.run(
        [cli, "receptance", "--track", "paper", "--source", "mid-span",
         "--distances", "0,0.6", "--f-min", "100", "--f-max", "1200", "--df", "100",
         "--out", str(out)],
        check=True,
    )
    rows = read_csv(out)
    freqs = np.arange(100.0, 1201.0, 100.0)
    g = railgreen.receptance(paper, paper.sleeper_bay_m / 2, [0.0, 0.6], freqs)
    assert g.shape == (2, len(freqs)) and g.dtype == np.complex128
    for r in rows:
        j = [0.0, 0.6].index(float(r["distance_m"]))
        f = list(freqs).index(float(r["frequency_hz"]))
        assert g[j, f].real == float(r["re_m_per_n"])
        assert g[j, f].imag == float(r["im_m_per_n"])
    assert len(rows) == g.size


def test_receptance_refuses_bad_input(paper):
    with pytest.raises(railgreen.ConfigError, match="frequencies_hz: value 1 is NaN"):
        railgreen.receptance(paper, 0.3, [0.0], [100.0, float("nan")])
    with pytest.raises(railgreen.ConfigError, match="negative"):
        railgreen.receptance(paper, 0.3, [0.0], [-1.0])
    with pytest.raises(railgreen.ConfigError, match="method: `fem`"):
        railgreen.receptance(paper, 0.3, [0.0], [100.0], method="fem")


def test_track_info_and_decay_rate(paper):
    info = railgreen.track_info(paper)
    assert 900 < info["pinned_pinned_hz"] < 1200
    assert info["sleeper_bay_m"] == paper.sleeper_bay_m
    centre, rate = railgreen.decay_rate(paper, lines_per_band=2)
    assert centre.shape == rate.shape == (18,)
    assert centre[0] == 100.0 and np.all(rate > 0)


# --- tables -------------------------------------------------------------------


def test_table_header_weights_and_round_trip(tiny, tmp_path):
    h = tiny.header
    assert (h["n_loads"], h["n_phases"]) == (2, 2)
    assert h["estimated_error"] == tiny.estimated_error > 0
    assert tiny.report["lags"] == h["memory_lags"]
    w = tiny.weights()
    assert w.shape == (2, 2, 2, tiny.n_lags) and w.dtype == np.float32
    assert not w.flags.writeable  # a view of the table's bytes
    assert np.all(np.isfinite(w)) and w[0, 0, 0, 0] > 0  # the point receptance's static part
    path = tmp_path / "t.rgt"
    tiny.save(path)
    back = railgreen.Table.open(path)
    assert back.to_bytes() == tiny.to_bytes() and len(back) == len(tiny)
    assert back.report is None
    np.testing.assert_array_equal(back.weights(), w)


def test_table_getters_and_repr_are_the_header(paper, tiny):
    i16 = railgreen.precompute(paper, 25.0, [0.0], storage="i16", progress=False, **TINY)
    for t in (tiny, i16):
        h = t.header
        got = (t.n_loads, t.n_phases, t.n_lags, t.n_modes, t.dt_s, t.speed_m_per_s)
        want = tuple(h[k] for k in ("n_loads", "n_phases", "n_lags", "n_modes", "dt_s", "speed_m_per_s"))
        assert got == want
        assert t.estimated_error == h["estimated_error"]
        assert t.weights().shape == (t.n_phases, t.n_loads, t.n_loads, t.n_lags)
        assert repr(t).startswith(
            f"Table(n_loads={h['n_loads']}, n_phases={h['n_phases']}, n_lags={h['n_lags']}, "
            f"n_modes={h['n_modes']}, dt_s="
        )
        assert f"storage={h['storage']}, bytes={len(t)}," in repr(t)
        k = railgreen.Kernel(t)
        assert repr(k) == (
            f"Kernel(n_loads={h['n_loads']}, n_lags={h['n_lags']}, n_modes={h['n_modes']}, "
            f"steps=0, table_bytes={len(t)})"
        )
    assert (tiny.header["storage"], i16.header["storage"]) == ("f32", "i16")
    assert (tiny.n_loads, i16.n_loads, i16.speed_m_per_s) == (2, 1, 25.0)


def test_table_files_open_as_the_cli_opens_them(tiny, tmp_path):
    path = tmp_path / "t.rgt"
    tiny.save(path)
    assert railgreen.Table.open(path).to_bytes() == tiny.to_bytes()
    # over the byte limit: refused before reading
    with pytest.raises(railgreen.TableError, match="more than the limit of 100 bytes"):
        railgreen.Table.open(path, max_bytes=100)
    # a large foreign file is refused by its header
    foreign = tmp_path / "foreign.bin"
    with open(foreign, "wb") as f:
        f.write(b"not a table")
        f.truncate(1 << 30)
    with pytest.raises(railgreen.TableError, match="not a railgreen table"):
        railgreen.Table.open(foreign)
    # a kernel keeps working after its Table is gone (it shares the bytes)
    k = railgreen.Kernel(railgreen.Table.open(path))
    w = k.run(np.full((10, 2), 1e3))
    assert np.isfinite(w).all()
    assert issubclass(railgreen.InternalError, railgreen.RailgreenError)


def test_save_replaces_files_only(tiny, tmp_path):
    path = tmp_path / "t.rgt"
    path.write_bytes(b"old")
    tiny.save(path)
    assert path.read_bytes() == tiny.to_bytes()
    with pytest.raises(OSError, match="not a regular file"):
        tiny.save("/dev/null")
    assert sorted(os.listdir(tmp_path)) == ["t.rgt"]


def test_bad_tables_are_table_errors_with_the_reader_message(tiny, tmp_path):
    data = bytearray(tiny.to_bytes())
    data[200] ^= 1
    with pytest.raises(railgreen.TableError, match="table corrupt: stored CRC-32"):
        railgreen.Table.from_bytes(bytes(data))
    with pytest.raises(railgreen.TableError, match="table truncated"):
        railgreen.Table.from_bytes(tiny.to_bytes()[:-8])
    with pytest.raises(railgreen.TableError, match="not a railgreen table"):
        railgreen.Table.from_bytes(b"\0" * 256)
    bad = tmp_path / "bad.rgt"
    bad.write_bytes(bytes(data))
    with pytest.raises(railgreen.TableError, match="bad.rgt: table corrupt"):
        railgreen.Table.open(bad)
    with pytest.raises(OSError, match="cannot read"):
        railgreen.Table.open(tmp_path / "missing.rgt")
    with pytest.raises(OSError, match="is a directory"):
        tiny.save(tmp_path)
    assert sorted(os.listdir(tmp_path)) == ["bad.rgt"]  # nothing half-written


def test_precompute_refuses_bad_scenarios_and_reports_progress(paper):
    with pytest.raises(railgreen.ConfigError, match="speed"):
        railgreen.precompute(paper, -5.0, [0.0], progress=False, **TINY)
    with pytest.raises(railgreen.ConfigError, match="conflicts"):
        railgreen.precompute(paper, 20.0, [0.0], dt_s=1e-4, samples_per_period=16)
    calls = []
    railgreen.precompute(paper, 20.0, [0.0], progress=lambda *a: calls.append(a), **TINY)
    assert calls and all(isinstance(s, str) and d <= t for s, d, t in calls)

    def boom(stage, done, total):
        raise RuntimeError("stop here")

    with pytest.raises(RuntimeError, match="stop here"):
        railgreen.precompute(paper, 20.0, [0.0], progress=boom, **TINY)


# --- the kernel -----------------------------------------------------------------


def test_kernel_run_is_the_cli_simulate(tiny, cli, tmp_path):
    path = tmp_path / "t.rgt"
    tiny.save(path)
    out = tmp_path / "sim.csv"
    subprocess.run(
        [cli, "simulate", "--table", str(path), "--load", "harmonic:freq=1067,amp=1",
         "--duration", "0.01", "--out", str(out)],
        check=True,
    )
    rows = read_csv(out)
    steps = len(rows) // 2
    loads = np.zeros((steps, 2))
    expected = np.zeros((steps, 2))
    for k, r in enumerate(rows):
        loads[k // 2, int(r["load_index"])] = float(r["load_n"])
        expected[k // 2, int(r["load_index"])] = float(r["displacement_m"])
    w = railgreen.Kernel(tiny).run(loads)
    assert w.shape == (steps, 2)
    np.testing.assert_array_equal(w, expected)  # the same f32 kernel, bit for bit


def test_kernel_step_push_reset_and_refusals(tiny):
    rng = np.random.default_rng(7)
    loads = rng.uniform(-1e5, 1e5, size=(40, 2))
    a, b = railgreen.Kernel(tiny), railgreen.Kernel(tiny)  # two states on one table
    stepped = np.array([a.step(p) for p in loads])
    np.testing.assert_array_equal(stepped, b.run(loads))
    assert a.steps == b.steps == 40
    with pytest.raises(railgreen.KernelError, match="load 1 is not finite"):
        a.step([0.0, float("nan")])
    with pytest.raises(railgreen.KernelError, match="3 loads given, the table has 2"):
        a.push([0.0, 0.0, 0.0])
    with pytest.raises(railgreen.KernelError, match="step 2: load 0 is not finite"):
        b.run(np.array([[0.0, 0.0], [1.0, 1.0], [np.inf, 0.0]]))
    assert a.steps == 40 and b.steps == 42  # refused steps change nothing
    a.reset()
    assert a.steps == 0
    fresh = railgreen.Kernel(tiny)
    np.testing.assert_array_equal(a.run(loads[:5]), fresh.run(loads[:5]))
    # float32 and integer arrays are accepted
    np.testing.assert_array_equal(
        railgreen.Kernel(tiny).run(loads.astype(np.float32)),
        railgreen.Kernel(tiny).run(loads.astype(np.float32).astype(np.float64)),
    )


def test_kernel_run_releases_the_gil(paper):
    table = railgreen.precompute(paper, 20.0, [0.0, 1.8], progress=False, **TINY)
    loads = np.ones((400_000, 2))
    ticks = []
    done = threading.Event()

    def ticker():
        while not done.is_set():
            ticks.append(1)
            done.wait(0.001)

    t = threading.Thread(target=ticker)
    t.start()
    railgreen.Kernel(table).run(loads)
    done.set()
    t.join()
    assert len(ticks) > 3  # the other thread ran during the Rust loop


# --- sweeps on a dask cluster -------------------------------------------------------


def test_sweep_on_a_local_dask_cluster(paper, tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    scenarios = railgreen.fleet(
        {"paper": paper, "soft": paper.replace({"support.pad.kr": 1.4e8})},
        {"single": [0.0], "bogie": [0.0, 1.8]},
        [20, 40.5],
        accuracy=1e-2,
        **TINY,
    )
    assert len(scenarios) == 8
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster, distributed.Client(cluster) as client:
        index = railgreen.sweep(scenarios, tmp_path / "tables", client=client)
        with pytest.raises(railgreen.ConfigError, match="appears twice"):
            railgreen.sweep(scenarios + scenarios[:1], tmp_path / "other", client=client)
    names = sorted(e["file"] for e in index["tables"])
    assert names[0] == "paper_bogie_v20.rgt" and "soft_single_v40p5.rgt" in names
    assert sorted(os.listdir(tmp_path / "tables")) == sorted(names + ["index.json"])
    for e in index["tables"]:
        t = railgreen.Table.open(tmp_path / "tables" / e["file"])
        assert t.speed_m_per_s == e["speed_m_per_s"]
        assert t.n_loads == len(e["load_positions_m"])
        assert t.header["track_hash"] == e["header"]["track_hash"]
    assert not (tmp_path / "other").exists()


# --- coupled runs and the onboard estimator ------------------------------------------


def test_interact_and_estimate_are_the_cli(tiny, cli, tmp_path):
    path = tmp_path / "t.rgt"
    tiny.save(path)
    spec = "dip:depth=2e-4,length=0.3,at=0.5"
    out = tmp_path / "interact.csv"
    subprocess.run(
        [cli, "interact", "--table", str(path), "--roughness", spec,
         "--duration", "0.02", "--out", str(out)],
        check=True, capture_output=True,
    )
    rows = read_csv(out)
    steps = len(rows) // 2
    run = railgreen.interact(tiny, spec, steps)
    assert run["contact_force_n"].shape == (steps, 2)
    for k, r in enumerate(rows):
        s, j = k // 2, int(r["wheel"])
        assert run["contact_force_n"][s, j] == float(r["contact_force_n"])
        assert run["rail_displacement_m"][s, j] == float(r["rail_displacement_m"])
        assert run["in_contact"][s, j] == (r["in_contact"] == "1")
    assert run["contact_force_n"].max() > run["contact_force_n"].min()  # the dip is felt
    # the estimator on the coupled run's axle-box accelerations, as `estimate` on the same file
    accel = run["wheel_acceleration_m_per_s2"]
    meas = tmp_path / "meas.csv"
    with open(meas, "w") as f:
        f.write("time_s,accel_0_m_per_s2,accel_1_m_per_s2\n")
        for s in range(steps):
            f.write(f"{float(run['time_s'][s])!r},{float(accel[s, 0])!r},{float(accel[s, 1])!r}\n")
    est_csv = tmp_path / "est.csv"
    subprocess.run(
        [cli, "estimate", "--table", str(path), "--measurements", str(meas), "--out", str(est_csv)],
        check=True, capture_output=True,
    )
    est = railgreen.estimate(tiny, accel)
    for k, r in enumerate(read_csv(est_csv)):
        assert est["contact_force_n"][k // 2, int(r["wheel"])] == float(r["contact_force_n"])
        # valid from the same step as the CLI's `settled` column
        assert est["settled"][k // 2] == (r["settled"] == "1")
    assert est["settled"][est["settled_from_step"]:].all() and not est["settled"][:est["settled_from_step"]].any()
    with pytest.raises(railgreen.ConfigError, match="roughness"):
        railgreen.interact(tiny, "dip:depth=2e-4,length=-1,at=0", steps)
    with pytest.raises(railgreen.ConfigError, match="wheels\\[0\\]: `static_load_n` missing"):
        railgreen.interact(tiny, spec, steps, wheels=[{"unsprung_mass_kg": 600.0}] * 2)
    with pytest.raises(railgreen.KernelError, match="estimate"):
        railgreen.estimate(tiny, np.full((10, 2), np.nan))
