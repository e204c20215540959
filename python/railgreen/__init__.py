"""railgreen: rail deflection under moving wheel loads.

Track receptances of the infinite periodic track, Green's-matrix tables of a
moving-load scenario, and the table kernel that runs them step by step, as in
the `railgreen` command line and the Rust crates (Python bindings, PyO3).

    >>> import railgreen
    >>> track = railgreen.Track.preset("paper")
    >>> table = railgreen.precompute(track, 20.0, [0.0, 1.8], accuracy=1e-2)
    >>> kernel = railgreen.Kernel(table)
    >>> w = kernel.run(loads)            # loads[step, wheel] in N -> metres

Every error is a `railgreen.RailgreenError` (a ValueError) subclass with the
Rust library's message, or an OSError for files.
"""

from ._railgreen import (
    PRESETS,
    ConfigError,
    InternalError,
    Kernel,
    KernelError,
    Params,
    RailgreenError,
    SolveError,
    Table,
    TableError,
    Track,
    decay_rate,
    estimate,
    interact,
    receptance,
    track_info,
)
from ._railgreen import precompute as _precompute
from .sweep import fleet, sweep

__all__ = [
    "PRESETS",
    "ConfigError",
    "InternalError",
    "Kernel",
    "KernelError",
    "Params",
    "RailgreenError",
    "SolveError",
    "Table",
    "TableError",
    "Track",
    "decay_rate",
    "estimate",
    "fleet",
    "interact",
    "precompute",
    "receptance",
    "sweep",
    "track_info",
]


def _tqdm_progress():
    """A progress callback drawing one tqdm bar per build stage, or None without tqdm."""
    try:
        from tqdm.auto import tqdm
    except ImportError:
        return None
    bars = {}

    def progress(stage, done, total):
        bar = bars.get(stage)
        if bar is None:
            bar = bars[stage] = tqdm(total=total, desc=stage, leave=False)
        bar.total = total
        bar.n = done
        bar.refresh()
        if done >= total:
            bar.close()

    return progress


def precompute(track, speed_m_per_s, positions_m, *, progress=None, **options):
    """Build the Green's-matrix table of a moving-load scenario.

    track: a `Track`; speed_m_per_s: train speed (m/s); positions_m: initial
    positions of the N loads (m). Options as `railgreen precompute`: dt_s,
    frequency_hz, samples_per_period, accuracy (default 1e-3), phases,
    memory_s, storage ("f32" or "i16"), tail ("modal" or "none"),
    points_per_bay. progress: a callable (stage, done, total), False for
    none; by default a tqdm bar when tqdm is installed.

    Returns a `Table`; raises ConfigError for bad parameters, SolveError if
    the build fails.
    """
    if progress is None:
        progress = _tqdm_progress()
    elif progress is False:
        progress = None
    return _precompute(track, speed_m_per_s, list(positions_m), progress=progress, **options)
