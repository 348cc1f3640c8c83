"""The Dask cluster a job runs on: an embedded LocalCluster, a running scheduler, or workers
started through SLURM or PBS by dask-jobqueue. dlbatch brings no scheduler of its own."""

from __future__ import annotations

import logging
import os
import signal
import threading
from collections.abc import Callable, Iterator
from contextlib import AbstractContextManager, ExitStack, contextmanager
from dataclasses import dataclass, field
from typing import Any

from dlbatch.job import RESOURCE


def machine_cores() -> int:
    """The cores this process may run on (its affinity mask, which containers and batch
    systems narrow), at least 1."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


def default_workers(cores: int) -> int:
    """LocalCluster workers for a machine of ``cores``: one per 4 cores, but at least 2 (so
    that one dlrender's start-up and image writes overlap another's rendering) and at most
    ``cores``. bench/batch_bench.py measures the difference."""
    return min(cores, max(2, cores // 4))


@dataclass
class LocalOptions:
    workers: int | None = None  # None: default_workers(machine_cores())
    threads: int | None = None  # dlrender --threads; None: cores / workers
    dashboard: str | None = None  # e.g. ":8787"; None: no dashboard


@dataclass
class JobQueueOptions:
    system: str  # "slurm" or "pbs"
    queue: str | None = None
    account: str | None = None
    cores: int | None = None
    memory: str | None = None
    walltime: str | None = None
    jobs: int = 1
    interface: str | None = None
    job_extra: list[str] = field(default_factory=list)
    threads: int | None = None  # dlrender --threads; None: cores
    log_directory: str | None = None  # where the batch system writes the jobs' own output


@dataclass
class Cluster:
    """A connected client and how chunks should ask for workers."""

    client: Any  # distributed.Client
    description: str
    resource: str | None  # the worker resource each chunk needs, if the workers offer it
    threads: int | None  # dlrender --threads for each chunk; None: dlrender's default
    slots: int  # chunks the cluster runs at once when it was connected (0: not known yet)


def _worker_slots(client: Any, resource: str | None) -> int:
    from dlbatch.job import worker_slots

    return worker_slots(client, resource)


# ------------------------------------------------------------------------------------------------
# Ctrl-C. A terminal sends SIGINT to its whole foreground process group: dlbatch and the
# LocalCluster's worker processes. Only dlbatch should act on it (cancel the chunks, shut the
# cluster down, say "dlbatch: interrupted"); a worker would print a traceback of its own.
#
# dlbatch itself never ignores SIGINT, not even for a moment, and never relies on blocking it
# in the main thread alone: SIGINT is sent to the process, and the kernel hands it to any
# thread that does not block it (importing distributed already starts a native thread). A
# Ctrl-C that such a thread takes while dlbatch ignores SIGINT is lost, and dlbatch runs on;
# one it takes while the main thread blocks SIGINT runs Python's handler anyway, raising
# KeyboardInterrupt in the main thread at once. So Ctrl-C is deferred by a Python-level handler
# (sigint_deferred), which runs in the main thread whichever thread the signal came to.

_FORKSERVER_SIGINT = "dlbatch._forkserver_sigint"


def _start_forkserver_ignoring_sigint() -> None:
    """Makes the LocalCluster's workers ignore SIGINT, restarted ones too: they are forked from
    multiprocessing's forkserver, whose first preloaded module (_forkserver_sigint) ignores
    SIGINT; the forkserver hands its children that disposition. Until that import the
    forkserver is protected by the signal mask it inherits: SIGINT blocked here while it is
    spawned. (A worker spawned by the nanny cannot be given either: it is a new Python,
    started by dlbatch, which must not ignore SIGINT itself, and a Python started with SIGINT
    at its default installs KeyboardInterrupt.) The forkserver preloads distributed, so
    workers also start faster than spawned ones."""
    import multiprocessing.forkserver
    import multiprocessing.resource_tracker

    import dask
    from distributed.utils import get_mp_context

    # Set for the process, not a block: the nanny reads it again for each restart.
    dask.config.set({"distributed.worker.multiprocessing-method": "forkserver"})
    context = get_mp_context()  # sets distributed's preload, which must precede the start
    # multiprocessing has no getter for the list: read it where it keeps it, else distributed's
    # first module, which is what makes workers start fast.
    preload = list(getattr(getattr(multiprocessing.forkserver, "_forkserver", None),
                           "_preload_modules", None) or ["distributed"])
    if _FORKSERVER_SIGINT not in preload:
        context.set_forkserver_preload([_FORKSERVER_SIGINT, *preload])
    with sigint_deferred():
        # The forkserver starts the resource tracker unless it runs, and that unblocks SIGINT
        # in the calling thread: started first, so that SIGINT stays blocked below.
        multiprocessing.resource_tracker.ensure_running()
        mask = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
        try:
            multiprocessing.forkserver.ensure_running()
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, mask)


@contextmanager
def sigint_deferred() -> Iterator[None]:
    """A Ctrl-C that comes while inside is acted on (as a KeyboardInterrupt, with Python's
    default handler) on the way out, not where it lands, so that a cluster is never left half
    started or half closed (distributed asserts on closing a cluster whose workers are still
    starting). Only the main thread can change signal handlers: elsewhere, nothing is
    deferred."""
    if threading.current_thread() is not threading.main_thread() or \
            signal.getsignal(signal.SIGINT) is None:  # a handler not set from Python: kept
        yield
        return
    caught: list[int] = []

    def defer(signum: int, frame: Any) -> None:
        caught.append(signum)

    previous = signal.signal(signal.SIGINT, defer)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
        if caught:
            if callable(previous):
                previous(signal.SIGINT, None)  # default_int_handler: raises KeyboardInterrupt
            elif previous == signal.SIG_DFL:
                signal.raise_signal(signal.SIGINT)
            # SIG_IGN: the Ctrl-C is dropped, as it would have been.


@contextmanager
def _shielded(start: Callable[[ExitStack], Cluster]) -> Iterator[Cluster]:
    """The cluster ``start`` builds on an ExitStack, started and closed with Ctrl-C deferred
    (see sigint_deferred): neither half-started nor half-closed by a Ctrl-C."""
    stack = ExitStack()
    try:
        with sigint_deferred():
            cluster = start(stack)
        yield cluster
    finally:
        with sigint_deferred():
            stack.close()


def local_cluster(options: LocalOptions, retries: int) -> AbstractContextManager[Cluster]:
    """An embedded LocalCluster of ``workers`` processes (each under a nanny that restarts it
    when it dies), one chunk at a time each, dlrender's threads splitting the cores."""
    _start_forkserver_ignoring_sigint()

    def start(stack: ExitStack) -> Cluster:
        import dask
        from distributed import Client, LocalCluster

        cores = machine_cores()
        workers = options.workers or default_workers(cores)
        threads = options.threads if options.threads is not None else max(1, cores // workers)
        # Without a dashboard the scheduler still serves its HTTP routes (health, metrics), by
        # default on 8787: a free port instead, so that a second dlbatch (or any Dask) on the
        # machine does not make it warn on the console.
        http = {} if options.dashboard is not None else {"dashboard_address": ":0"}
        # A chunk whose worker dies is rescheduled up to `retries` times, like one that fails.
        with dask.config.set({"distributed.scheduler.allowed-failures": retries}):
            cluster = stack.enter_context(LocalCluster(
                n_workers=workers, threads_per_worker=1, processes=True,
                resources={RESOURCE: 1}, dashboard_address=options.dashboard,
                scheduler_kwargs=http, silence_logs=logging.CRITICAL))
        client = stack.enter_context(Client(cluster))
        return Cluster(client=client,
                       description=f"a LocalCluster of {workers} workers x {threads} dlrender "
                                   f"threads ({cores} cores)",
                       resource=RESOURCE, threads=threads, slots=workers)

    return _shielded(start)


@contextmanager
def scheduler_cluster(address: str, threads: int | None, timeout: float) -> Iterator[Cluster]:
    """The workers of a running Dask scheduler, reached within ``timeout`` seconds (else
    OSError). Chunks ask for the "dlrender" resource when any worker offers it
    (``dask worker ... --resources dlrender=1``); otherwise each worker thread takes a chunk,
    so farm workers should run with ``--nthreads 1``. Ctrl-C is not deferred here: this starts
    no process, and a Ctrl-C should stop the wait for the scheduler at once."""
    from distributed import Client

    client = Client(address, timeout=f"{timeout}s")
    with client:
        resource = RESOURCE if _worker_slots(client, RESOURCE) > 0 else None
        slots = _worker_slots(client, resource)
        yield Cluster(client=client, description=f"the scheduler at {address} ({slots} "
                                                 f"worker slots now)",
                      resource=resource, threads=threads, slots=slots)


def make_jobqueue_cluster(options: JobQueueOptions, retries: int) -> Any:
    """A dask-jobqueue SLURMCluster or PBSCluster (not scaled: no job is submitted yet). Each
    job runs one worker process under a nanny offering one "dlrender" slot, so it renders one
    chunk at a time with all the job's cores. Options left out come from dask-jobqueue's
    configuration (jobqueue.yaml)."""
    import dask
    from dask_jobqueue import PBSCluster, SLURMCluster

    cls = {"slurm": SLURMCluster, "pbs": PBSCluster}[options.system]
    kwargs: dict[str, Any] = {
        "queue": options.queue, "account": options.account, "cores": options.cores,
        "memory": options.memory, "walltime": options.walltime, "interface": options.interface,
        "log_directory": options.log_directory,
    }
    kwargs = {k: v for k, v in kwargs.items() if v is not None}
    if options.job_extra:
        kwargs["job_extra_directives"] = list(options.job_extra)
    kwargs.update(processes=1, job_name="dlbatch",
                  worker_extra_args=["--resources", f"{RESOURCE}=1"])
    with dask.config.set({"distributed.scheduler.allowed-failures": retries}):
        return cls(**kwargs)


def jobqueue_cluster(options: JobQueueOptions, retries: int) -> AbstractContextManager[Cluster]:
    def start(stack: ExitStack) -> Cluster:
        from distributed import Client

        cluster = make_jobqueue_cluster(options, retries)
        stack.callback(cluster.close)
        cluster.scale(jobs=options.jobs)
        client = stack.enter_context(Client(cluster))
        threads = options.threads if options.threads is not None else options.cores
        return Cluster(client=client,
                       description=f"{options.jobs} {options.system.upper()} jobs "
                                   f"(scheduler {cluster.scheduler_address})",
                       resource=RESOURCE, threads=threads, slots=0)

    return _shielded(start)
