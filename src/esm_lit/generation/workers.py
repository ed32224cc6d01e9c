"""The worker pool of ``esm-lit generate``: episodes written in spawned processes, the first failure stops the run.

The parent never loads the renderer: ``run_job`` imports ``episode`` (numba, the renderer, the laser) when it
runs, so ``esm-lit generate`` starts fast and a worker whose numba cannot load reports it (``_worker_init``)
instead of breaking the pool at start-up.
"""
from __future__ import annotations

import multiprocessing as mp
import time
from concurrent.futures import FIRST_EXCEPTION, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from esm_lit.episodes.format import write_episode
from esm_lit.generation.jobs import EpisodeJob


class GenerateError(RuntimeError):
    """A run that stopped (full disk, a worker that cannot start); the message is one line for the user."""


#: why this worker process could not start (set by _worker_init, raised by the first job it gets)
_INIT_ERROR: str | None = None


def _worker_init() -> None:
    """Worker setup (one OpenCV / numba thread). Never raises (a raising initializer breaks the pool with the
    child's traceback on stderr); a failure is raised by the worker's first job instead, so it reaches the parent."""
    global _INIT_ERROR
    try:
        import cv2
        import numba
        cv2.setNumThreads(0)
        numba.set_num_threads(1)
    except BaseException as e:  # noqa: BLE001 - reported by run_job
        _INIT_ERROR = f"{type(e).__name__}: {e}"


def run_job(args: tuple[EpisodeJob, dict, int, str | None]) -> tuple[str, float]:
    """Write one episode: ``args`` = (job, plain-dict dataset settings, batch size, twod3ds root or None).
    Returns (episode id, seconds)."""
    job, d, batch, twod3ds_out = args
    if _INIT_ERROR is not None:
        raise GenerateError(f"a worker process could not start: {_INIT_ERROR}")
    from esm_lit.generation.episode import make_episode  # loads numba: here, not in the parent (module docstring)
    t0 = time.perf_counter()
    try:
        write_episode(make_episode(job, d, batch, twod3ds_out), job.folder)
    except OSError as e:
        if e.filename is None:  # a failed write() names no file: name the episode
            raise OSError(e.errno, e.strerror or str(e), job.folder) from None
        raise
    return job.episode_id, time.perf_counter() - t0


def run_pool(args: list, workers: int, bar: Any) -> int:
    """Run the jobs in ``workers`` spawned processes; returns how many finished. The first failure cancels the jobs
    not yet started, lets running ones finish (their episodes are kept) and is raised with ``episodes_done`` set;
    a worker that dies or cannot start is a GenerateError, never a respawn loop."""
    ex = ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn"), initializer=_worker_init)
    futures = []
    try:
        futures = [ex.submit(run_job, a) for a in args]
        pending = set(futures)
        while pending:
            finished, pending = wait(pending, return_when=FIRST_EXCEPTION)
            bar.update(sum(f.exception() is None for f in finished))
            for f in finished:
                e = f.exception()
                if isinstance(e, BrokenProcessPool):
                    raise GenerateError(f"a worker process died before finishing its episode ({e}); its own "
                                        f"error, if any, is printed above")
                if e is not None:
                    raise e
    except BaseException as e:
        ex.shutdown(wait=True, cancel_futures=True)  # running jobs finish; their episodes are kept
        e.episodes_done = sum(f.done() and not f.cancelled() and f.exception() is None  # type: ignore
                              for f in futures)
        raise
    ex.shutdown(wait=True)
    return len(futures)
