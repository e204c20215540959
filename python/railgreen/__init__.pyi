from typing import Any, Callable, Iterable, Mapping, Optional, Sequence, Union

from ._railgreen import (
    PRESETS as PRESETS,
    ConfigError as ConfigError,
    InternalError as InternalError,
    Kernel as Kernel,
    KernelError as KernelError,
    Params as Params,
    RailgreenError as RailgreenError,
    SolveError as SolveError,
    Table as Table,
    TableError as TableError,
    Track as Track,
    decay_rate as decay_rate,
    estimate as estimate,
    interact as interact,
    receptance as receptance,
    track_info as track_info,
)

def precompute(
    track: Track,
    speed_m_per_s: float,
    positions_m: Sequence[float],
    *,
    progress: Union[None, bool, Callable[[str, int, int], None]] = None,
    **options: Any,
) -> Table: ...
def fleet(
    tracks: Mapping[str, Track],
    layouts: Mapping[str, Sequence[float]],
    speeds_m_per_s: Iterable[float],
    **options: Any,
) -> list[dict[str, Any]]: ...
def sweep(
    scenarios: Iterable[Mapping[str, Any]], out_dir: str, *, client: Optional[Any] = None
) -> dict[str, Any]: ...
