# SPDX-License-Identifier: BSD-3-Clause
"""Running a sweep on Dask distributed, with progress and Ctrl-C."""
from __future__ import annotations

import shutil
import sys
import time
import uuid
from pathlib import Path
from typing import Any, Callable

import numpy as np

from .. import _core
from .._checks import real, whole
from .._files import output_folder
from .limits import DEFAULT_MAX_CHUNK_BYTES, FAILED, PENDING, SweepError
from .spec import Sweep, layout, load_sweep
from .store import SweepReport, _chunks_to_run, _create_store, _stored_status, store_chunk


def _progress_bar(progress: Any, total: int, initial: int) -> Callable[[int], None]:
    if callable(progress):
        done = [initial]

        def call(n: int) -> None:
            done[0] += n
            progress(done[0], total)
        return call
    if progress is None:
        progress = sys.stderr.isatty()
    if not progress:
        return lambda n: None
    from tqdm import tqdm

    bar = tqdm(total=total, initial=initial, unit="run", desc="sweep", file=sys.stderr, smoothing=0.05)

    def update(n: int) -> None:
        bar.update(n)
        if bar.n >= total:
            bar.close()
    update.bar = bar  # type: ignore[attr-defined]
    return update


def _cluster_arguments(client: Any, scheduler: Any, workers: Any) -> int | None:
    """Checks how the sweep reaches its cluster; the local cluster's worker count."""
    from distributed import Client

    if client is not None:
        if scheduler is not None or workers is not None:
            raise SweepError("give client, or scheduler / workers, not both")
        if not isinstance(client, Client):
            raise SweepError(f"client = {client!r}: expected a distributed.Client")
        return None
    if scheduler is not None:
        if workers is not None:
            raise SweepError("workers: an existing cluster (scheduler) has its own workers")
        if not isinstance(scheduler, str) or not scheduler:
            raise SweepError(f"scheduler = {scheduler!r}: expected an address such as 'tcp://10.0.0.5:8786'")
        return None
    import os

    return (os.cpu_count() or 1) if workers is None else whole("workers", workers, 1, 4096, error=SweepError)


def _client(client: Any, scheduler: str | None, workers: int | None) -> tuple[Any, Any]:
    """(client, cluster we own or None), from arguments _cluster_arguments accepted."""
    import logging

    from distributed import Client, LocalCluster

    if client is not None:
        return client, None
    if scheduler is not None:
        try:
            # Dask's own connect timeout (distributed.comm.timeouts.connect, 30 s by default).
            return Client(scheduler), None
        except (OSError, TimeoutError, ValueError) as e:
            raise SweepError(f"scheduler = {scheduler!r}: cannot connect ({e})") from None
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=":0",
                           silence_logs=logging.ERROR)
    return Client(cluster), cluster


def sweep(definition: str | Path | dict[str, Any] | Sweep, store: str | Path, *, client: Any = None,
          scheduler: str | None = None, workers: int | None = None, progress: Any = None, force: bool = False,
          max_chunk_bytes: float = DEFAULT_MAX_CHUNK_BYTES) -> SweepReport:
    """Runs every run of `definition` (a sweep file, a dict, or load_sweep's Sweep) not yet in
    `store` (a Zarr folder) on Dask distributed: `client` (a distributed.Client), `scheduler` (the
    address of a running cluster) or, by default, a LocalCluster of `workers` processes (one per
    core).  Each chunk of runs is written to the store as it completes; Ctrl-C, a killed worker or a
    killed client loses at most the chunks in flight, and calling again with the same arguments
    computes only what is missing.  `progress`: True (a tqdm bar on stderr), False, a callable
    progress(done, total), or None (a bar when stderr is a terminal)."""
    sw = definition if isinstance(definition, Sweep) else load_sweep(definition)
    if not isinstance(store, (str, Path)) or not str(store):
        raise SweepError(f"store = {store!r}: expected a folder path for the Zarr store")
    try:
        output_folder("store", store)
    except ValueError as e:
        raise SweepError(str(e)) from None
    if not isinstance(force, (bool, np.bool_)):
        raise SweepError(f"force = {force!r}: expected True or False")
    limit = real("max_chunk_bytes", max_chunk_bytes, positive=True, error=SweepError)
    if not (progress is None or isinstance(progress, (bool, np.bool_)) or callable(progress)):
        raise SweepError(f"progress = {progress!r}: expected True, False, None or a callable progress(done, total)")
    workers = _cluster_arguments(client, scheduler, workers)
    store = Path(store)
    shape = layout(sw)
    need = shape.chunk_bytes(sw.chunk_runs)
    if need > limit:
        raise SweepError(f"a chunk of {sw.chunk_runs} runs holds {need / 2**20:.1f} MiB of results ({shape.rows} "
                         f"rows of {len(shape.signals)} signals each), above max_chunk_bytes = {limit / 2**20:.1f} "
                         f"MiB; raise sweep.decimation, record fewer signals, lower sweep.chunk_runs, or raise "
                         f"max_chunk_bytes")
    status = _stored_status(sw, store, bool(force))
    report = SweepReport(store, sw.runs)
    if status is not None:
        report.reused = int(np.count_nonzero(status != PENDING))
        report.failed = int(np.count_nonzero(status == FAILED))
        if report.reused == sw.runs:
            return report
    import zarr

    start = time.perf_counter()  # reset when the runs start: wall_s is the time they took
    # The cluster before the store: a sweep that cannot reach its cluster writes nothing.
    dask_client, cluster = _client(client, scheduler, workers)
    advance: Callable[[int], None] = lambda n: None  # noqa: E731 (replaced once the store is open)
    c = sw.chunk_runs
    inflight: dict[Any, int] = {}
    try:
        if status is None:
            if store.exists():  # another sweep's, and force
                shutil.rmtree(store)
            store.parent.mkdir(parents=True, exist_ok=True)
            _create_store(sw, shape, store)
            status = np.zeros(sw.runs, np.int8)
        todo = _chunks_to_run(status, c)
        group = zarr.open_group(str(store), mode="r+", zarr_format=2)
        path, ident = str(store.resolve()), group.attrs["sweep_id"]
        advance = _progress_bar(progress, sw.runs, report.reused)
        report.workers = len(dask_client.scheduler_info(n_workers=-1)["workers"])
        window = max(2, 2 * max(1, report.workers))
        queue = iter(todo)
        start = time.perf_counter()

        def submit() -> None:
            for k in queue:
                runs = range(k * c, min(sw.runs, (k + 1) * c))
                scenarios = [sw.scenario(i) for i in runs]
                f = dask_client.submit(store_chunk, path, ident, k * c, scenarios, sw.decimation, shape, sw.engine,
                                       pure=False, key=f"mobarm-sweep-{k}-{uuid.uuid4().hex[:8]}")
                inflight[f] = k
                if len(inflight) >= window:
                    return

        submit()
        while inflight:
            finished = [f for f in inflight if f.done()]
            if not finished:
                time.sleep(0.02)  # a bounded wait: Ctrl-C reaches the client within it
                continue
            for f in finished:
                k = inflight.pop(f)
                n = min(sw.runs, (k + 1) * c) - k * c
                try:
                    result = f.result()
                except SweepError:  # a worker that cannot reach the store: no other will either
                    raise
                except Exception as e:  # a lost worker or cluster: the chunk stays to be computed
                    report.lost += n
                    report.lost_error = report.lost_error or f"{type(e).__name__}: {e}"
                    advance(0)
                    continue
                finally:
                    f.release()
                if result.get("mobarm") != _core.__version__:
                    raise SweepError(f"a worker runs mobarm {result.get('mobarm')}, this client "
                                     f"{_core.__version__}: install the same version on the cluster")
                group["status"][k * c:k * c + n] = result["status"]
                report.computed += n
                report.failed += int(np.count_nonzero(result["status"] == FAILED))
                del result
                advance(n)
            submit()
    except BaseException:
        for f in inflight:
            f.cancel()
        raise
    finally:
        bar = getattr(advance, "bar", None)
        if bar is not None:
            bar.close()
        if cluster is not None:
            dask_client.close()
            cluster.close()
        report.wall_s = time.perf_counter() - start
    return report
