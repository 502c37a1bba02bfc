"""Type stubs of the ``towfleet`` module (built from python/src/lib.rs; docs/python.md)."""

import os
from typing import Any, Dict, List, Optional, Sequence, Union

import numpy as np
import numpy.typing as npt

__version__: str

Config = Union[str, Dict[str, Any]]
"""TOML text, or a dict written as TOML (errors name the file ``<dict>``)."""

class ConfigError(ValueError):
    """A scenario or sweep spec that does not load."""

    message: str
    file: Optional[str]
    line: Optional[int]
    field: Optional[str]

class SimulationError(RuntimeError):
    """A run that failed, or a bad value between steps."""

def run(config: Optional[Config] = None) -> Dict[str, Any]:
    """Runs a scenario (``None``: the embedded paper Case 3) to its end.

    Returns ``{"summary": dict, "times": ndarray (T,), "states": ndarray (T, N, 6),
    "names": list of N str}``; a state is ``x, y, psi, u, v, r``.
    """

def check(config: Optional[Config] = None) -> str:
    """Validates a scenario without running it; returns its name."""

def sweep(
    spec: Union[str, "os.PathLike[str]"],
    runs: Optional[Sequence[int]] = None,
    threads: Optional[int] = None,
    out: Optional[Union[str, "os.PathLike[str]"]] = None,
    plots: bool = True,
) -> List[Dict[str, Any]]:
    """Runs a sweep spec file (every run, or those of ``runs``, in that order) on ``threads``
    threads (``None``: the machine's parallelism) with the GIL released: one dict per row,
    keyed by results.csv's header.

    With ``out``, writes the sweep folder of ``towfleet sweep SPEC --out OUT`` (chunks kept from
    an earlier call, results.csv, aggregate.csv, the figures unless ``plots=False``) and
    returns the rows of its results.csv read back (``runs`` must be ``None``). Raises
    ``ValueError`` for a folder that is not a sweep folder or holds another spec's sweep,
    ``OSError`` when a file cannot be written.
    """

def sweep_runs(spec: Union[str, "os.PathLike[str]"]) -> int:
    """The number of runs of a sweep spec file (run indices are 0 .. N-1)."""

class Simulation:
    """A simulation stepped from Python."""

    def __init__(self, config: Optional[Config] = None) -> None: ...
    def step(self, n: int = 1) -> int:
        """Advances up to ``n`` steps (the GIL released); returns the steps taken."""
    @property
    def time(self) -> float: ...
    @property
    def steps(self) -> int: ...
    @property
    def finished(self) -> bool: ...
    @property
    def names(self) -> List[str]: ...
    def state(self) -> npt.NDArray[np.float64]:
        """Every vehicle's state now, shape (N, 6): x, y, psi, u, v, r."""
    def set_target(self, vehicle: Union[int, str], target: Sequence[float]) -> None:
        """Sets a vehicle's target (m) for the next steps."""
    def set_track_metrics(self, on: bool) -> None:
        """Whether the following steps update the summary's per-vehicle tracks (path
        lengths, stall clocks, the follower-leader range); on by default. Off, the
        trajectory and every other metric are unchanged, and the summary has
        ``tracks_skipped: True`` with those fields ``None`` (not measured)."""
    def set_obstacle(
        self, index: int, centre: Sequence[float], radius: Optional[float] = None
    ) -> None:
        """Moves disc obstacle ``index`` to ``centre`` (m), with a new ``radius`` (m) if given
        (the safety distance keeps its margin over the radius), for the next steps.

        Raises ``IndexError`` for an unknown obstacle, ``SimulationError`` for a non-finite
        centre, a negative or non-finite radius, or a disc that would hold a vehicle inside
        its safety distance.
        """
    def obstacle_centres(self) -> npt.NDArray[np.float64]:
        """Every disc obstacle's centre now (m), shape (M, 2)."""
    def finish(self) -> Dict[str, Any]:
        """Ends the run: its result as ``run`` returns it."""
