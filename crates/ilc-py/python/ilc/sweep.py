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
from typing import Any, Dict, List, Optional, Tuple, Union

from . import _native

__all__ = ["PreparedRun", "SweepError", "prepare", "run", "run_one", "summarize"]


class SweepError(RuntimeError):
    """Some runs of a sweep failed; the others ran and the summary was written.

    ``failures`` holds ``(PreparedRun, exception)`` in grid order, ``rows`` the summary rows
    (the failed runs as their folders left them). The first failure is the ``__cause__``.
    """

    def __init__(self, failures: List[Tuple["PreparedRun", BaseException]], total: int, rows: List[Dict[str, Any]]):
        first, error = failures[0]
        super().__init__(f"{len(failures)} of {total} runs failed; first: {first.name}: {error}")
        self.failures = failures
        self.rows = rows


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
    after the other in this process) and returns the summary rows.

    The same on both paths: a failing run does not stop the others; once all have ended the
    summary is written and, if any failed, :class:`SweepError` is raised (its ``failures`` in
    grid order, the first as its cause). Rerunning resumes every unfinished run from its
    checkpoint."""
    runs = prepare(file)
    failures: List[Tuple[PreparedRun, BaseException]] = []
    if executor is None:
        for r in runs:
            try:
                run_one(r.experiment, r.folder)
            except Exception as e:  # noqa: BLE001 - every run's outcome is collected first
                failures.append((r, e))
    else:
        futures = [executor.submit(run_one, r.experiment, r.folder) for r in runs]
        for r, fut in zip(runs, futures):
            try:
                fut.result()
            except Exception as e:  # noqa: BLE001 - every run's outcome is collected first
                failures.append((r, e))
    rows = summarize(file)
    if failures:
        raise SweepError(failures, len(runs), rows) from failures[0][1]
    return rows
