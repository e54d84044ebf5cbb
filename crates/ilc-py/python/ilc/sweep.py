"""Sweeps: a grid of experiments on any ``concurrent.futures``-style executor.

The sweep file is the one ``ilc sweep FILE`` reads (a base experiment, a ``[grid]`` of keys
with lists of values, an output folder). :func:`prepare` expands it into ordinary experiment
files and run folders (named by the grid values, so a run's place never depends on who runs
it or when); each run is an independent ``ilc run`` resumed from its own checkpoint; and
:func:`summarize` writes ``summary.csv`` / ``summary.json`` from the run folders' reports in
grid order. Results therefore do not depend on where or in which order the runs ran: a
``ThreadPoolExecutor``, a ``ProcessPoolExecutor`` or a Dask cluster
(``distributed.Client(...).get_executor()``) give the same summary bit for bit.
"""

from __future__ import annotations

from concurrent.futures import Executor
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Dict, List, Optional, Union

from . import _native

__all__ = ["PreparedRun", "prepare", "run", "run_one", "summarize"]


@dataclass(frozen=True)
class PreparedRun:
    """One run of a sweep: its name, its grid values, its experiment file and run folder."""

    name: str
    values: Dict[str, str]
    experiment: str
    folder: str


def prepare(file: Union[str, Path]) -> List[PreparedRun]:
    """Reads the sweep ``file`` and writes one experiment file per grid point (each checked
    as ``ilc run`` would before it starts); the runs in grid order."""
    return [
        PreparedRun(name, dict(values), experiment, folder)
        for name, values, experiment, folder in _native.sweep_prepare(str(file))
    ]


def run_one(experiment: str, folder: str) -> str:
    """Runs one prepared run into its folder, resumed from its checkpoint when it has one
    (what a worker executes; a plain module-level function so that it pickles)."""
    return _native.sweep_run(experiment, folder)


def summarize(file: Union[str, Path]) -> List[Dict[str, Any]]:
    """Writes the sweep's ``summary.csv`` and ``summary.json`` from its run folders; returns
    the rows."""
    return _native.sweep_summarize(str(file))


def run(file: Union[str, Path], executor: Optional[Executor] = None) -> List[Dict[str, Any]]:
    """Runs the sweep ``file`` on ``executor`` (anything with ``submit(fn, *args)`` returning
    futures, e.g. a ``concurrent.futures`` pool or a Dask ``Client.get_executor()``; None: one
    after the other in this process) and returns the summary rows. A failing run does not stop
    the others: once all have ended, the first failure (in grid order) is raised; rerunning
    resumes every unfinished run from its checkpoint."""
    runs = prepare(file)
    if executor is None:
        for r in runs:
            run_one(r.experiment, r.folder)
    else:
        futures = [executor.submit(run_one, r.experiment, r.folder) for r in runs]
        failures: List[tuple[PreparedRun, BaseException]] = []
        for r, fut in zip(runs, futures):
            try:
                fut.result()
            except Exception as e:  # noqa: BLE001 - every run's outcome is collected first
                failures.append((r, e))
        if failures:
            first, error = failures[0]
            raise RuntimeError(f"{len(failures)} of {len(runs)} runs failed; first: {first.name}: {error}") from error
    return summarize(file)
