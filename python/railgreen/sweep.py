"""Table sweeps (layouts x speeds x tracks) mapped over a dask.distributed cluster."""

import json
import os
import shutil
import tempfile
import time


def fleet(tracks, layouts, speeds_m_per_s, **options):
    """Named scenarios for every track x wheel layout x speed.

    tracks: {name: Track}; layouts: {name: positions_m}; speeds_m_per_s: an
    iterable of speeds; options: precompute options shared by all (e.g.
    accuracy=1e-2). Names are "{track}_{layout}_v{speed}" with the speed in
    m/s ("." as "p").
    """
    out = []
    for tname, track in tracks.items():
        for lname, positions in layouts.items():
            for v in speeds_m_per_s:
                speed = float(v)
                tag = f"{speed:g}".replace(".", "p")
                out.append(
                    dict(
                        name=f"{tname}_{lname}_v{tag}",
                        track=track,
                        speed_m_per_s=speed,
                        positions_m=[float(x) for x in positions],
                        **options,
                    )
                )
    return out


def _build(job):
    """On a worker: one table from a job whose track is TOML text."""
    from . import Track, precompute

    job = dict(job)
    name = job.pop("name")
    track = Track.from_toml(job.pop("track_toml"))
    t0 = time.perf_counter()
    table = precompute(
        track, job.pop("speed_m_per_s"), job.pop("positions_m"), progress=False, **job
    )
    return name, table.to_bytes(), table.header, time.perf_counter() - t0


def _check_name(name):
    if not name or name in (".", "..") or "/" in name or "\\" in name or name.startswith("."):
        from . import ConfigError

        raise ConfigError(f"scenario name {name!r}: must be a plain file stem")
    return name


def sweep(scenarios, out_dir, *, client=None):
    """Build one table per scenario on a dask.distributed cluster.

    scenarios: dicts with `name`, `track` (a Track), `speed_m_per_s`,
    `positions_m` and any precompute options (e.g. from `fleet`). client: a
    `dask.distributed.Client` (default: the current one). Every table is
    built on a worker and sent back; `out_dir/NAME.rgt` and
    `out_dir/index.json` (per table: name, file, speed, positions, bytes,
    estimated error, build time, header) are written together at the end:
    all of them or none. A failed build raises its error and writes nothing.
    Returns the index as a dict.
    """
    from dask.distributed import get_client

    client = client or get_client()
    jobs = []
    seen = set()
    for s in scenarios:
        s = dict(s)
        name = _check_name(s.get("name", ""))
        if name in seen:
            from . import ConfigError

            raise ConfigError(f"scenario name {name!r} appears twice")
        seen.add(name)
        s["track_toml"] = s.pop("track").to_toml()
        jobs.append(s)
    if os.path.exists(out_dir) and not os.path.isdir(out_dir):
        raise OSError(f"{out_dir}: exists and is not a directory")
    futures = client.map(_build, jobs, pure=False)
    results = client.gather(futures)  # raises the first failed build's error
    os.makedirs(out_dir, exist_ok=True)
    staging = tempfile.mkdtemp(prefix=".sweep-", dir=out_dir)
    try:
        entries = []
        for job, (name, data, header, build_s) in zip(jobs, results):
            with open(os.path.join(staging, f"{name}.rgt"), "wb") as f:
                f.write(data)
            entries.append(
                dict(
                    name=name,
                    file=f"{name}.rgt",
                    speed_m_per_s=job["speed_m_per_s"],
                    load_positions_m=job["positions_m"],
                    bytes=len(data),
                    estimated_error=header["estimated_error"],
                    build_s=build_s,
                    header=header,
                )
            )
        index = dict(tables=entries)
        with open(os.path.join(staging, "index.json"), "w") as f:
            json.dump(index, f, indent=2)
        for e in entries:
            os.replace(os.path.join(staging, e["file"]), os.path.join(out_dir, e["file"]))
        os.replace(os.path.join(staging, "index.json"), os.path.join(out_dir, "index.json"))
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return index
