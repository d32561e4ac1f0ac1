"""Many independent simulations of one system: in this process, or on Dask workers.

``tune`` (fitness evaluations) and ``studies`` (Monte-Carlo samples) both map a task over a
batch of items, each item one simulation of the same system with a few parameters changed:

    ev = evaluator(system, task, workers=2)        # or scheduler="tcp://host:8786"
    results = ev(items)                            # task(system_copy, item) for each item
    ev.close()

``task`` is a module-level function (it travels to the workers by reference). The FMU files
travel as bytes (scattered once), so the workers need no shared filesystem; each worker
writes them into a private temporary directory once and removes it when it exits.

Dask by default starts a LocalCluster with one single-threaded worker process per core
(dashboard off), and stops it afterwards. ``scheduler="tcp://HOST:PORT"`` (or ``tls://``
with ``security=`` Dask's own TLS options) uses an existing cluster. A scheduler runs
whatever its clients send: connect only to one you trust (docs/failures.md, "Trust").
A worker that dies takes its running tasks with it: they are resubmitted (``RETRIES``
times) on the workers left; a lost cluster is a :class:`ClusterError` (exit code 1).
"""

import atexit
import hashlib
import logging
import os
import shutil
import sys

from orchestrator.errors import AgvCosimError, ConfigError
from orchestrator.files import private_tmpdir

CONNECT_TIMEOUT = 10.0  # [s] to reach an existing scheduler
# Settings of the local cluster: no HTTP routes (below), and no statistical profiler in the
# workers (it samples the running thread's stack every 10 ms for a dashboard that is off;
# measured 2026-12-16, one worker, six identical 40 s PID evaluations: median 1.49-1.66 s
# per evaluation with it, 1.38-1.49 s without)
NO_HTTP = {"distributed.scheduler.http.routes": [], "distributed.worker.http.routes": [],
           "distributed.worker.profile.enabled": False}
SCHEMES = ("tcp://", "tls://")


class ClusterError(AgvCosimError):
    """The Dask cluster could not be reached or lost the work of a batch."""


class Interrupted(KeyboardInterrupt):
    """A signal stopped a batch (an evaluator's call): ``done`` maps the position of each item
    that had finished to its result, so a caller can keep them (``sweep``)."""

    def __init__(self, done):
        super().__init__()
        self.done = done


def pack_fmus(system):
    """Read the system's FMU files: returns ``(system_with_keys, blobs)``.

    ``blobs`` maps a key (``"<sha256-prefix>-<file name>"``) to the file's bytes; the
    returned copy of the system names each FMU by its key, so a worker with no access
    to this machine's files can rebuild it with :func:`unpack_fmus`.
    """
    shipped = system.copy()
    blobs, keys = {}, {}
    for comp in shipped.components.values():
        path = os.path.abspath(comp.fmu)
        if path not in keys:
            with open(path, "rb") as f:
                data = f.read()
            key = f"{hashlib.sha256(data).hexdigest()[:16]}-{os.path.basename(path)}"
            keys[path] = key
            blobs[key] = data
        comp.fmu = keys[path]
    return shipped, blobs


def _store():
    """Per-process store of written FMU directories: on the Dask worker object when in one."""
    try:
        from distributed import get_worker
        worker = get_worker()
    except (ImportError, ValueError):
        worker = None
    holder = worker if worker is not None else _store
    if not hasattr(holder, "_agv_fmu_dirs"):
        holder._agv_fmu_dirs = {}
    return holder._agv_fmu_dirs


def unpack_fmus(shipped, blobs):
    """A copy of ``shipped`` whose FMU keys point to files written in a private temp dir
    (each distinct set of FMU files is written once per process, removed at its exit)."""
    store = _store()
    ident = hashlib.sha256("\n".join(sorted(blobs)).encode()).hexdigest()
    d = store.get(ident)
    if d is None or not os.path.isdir(d):
        d = private_tmpdir("fmus")
        atexit.register(shutil.rmtree, d, True)
        for key, data in blobs.items():
            tmp = os.path.join(d, f".{key}.part")
            with open(tmp, "wb") as f:
                f.write(data)
            os.replace(tmp, os.path.join(d, key))
        store[ident] = d
    system = shipped.copy()
    for comp in system.components.values():
        comp.fmu = os.path.join(d, comp.fmu)
    return system


def run_task(task, shipped, blobs, item):
    """What a worker runs: ``task`` on a copy of the shipped system, for ``item``."""
    return task(unpack_fmus(shipped, blobs), item)


class LocalEvaluator:
    """Every item in this process, one after the other (tests, debugging, ``workers=0``)."""

    n_workers = 0
    where = "this process (no Dask)"

    def __init__(self, system, task):
        self.task = task
        self.shipped, self.blobs = pack_fmus(system)

    def __call__(self, items):
        results = []
        try:
            for item in items:
                results.append(run_task(self.task, self.shipped, self.blobs, item))
        except KeyboardInterrupt:
            raise Interrupted(dict(enumerate(results))) from None
        return results

    def close(self):
        pass


def check_scheduler(scheduler, connect_timeout=CONNECT_TIMEOUT, security=None):
    """ConfigError unless ``scheduler`` is a tcp:// or tls:// address and the timeout is a
    finite number > 0 (checked before anything is started)."""
    if scheduler is not None and not str(scheduler).startswith(SCHEMES):
        raise ConfigError(f"scheduler address must start with {' or '.join(SCHEMES)}, "
                          f"got {str(scheduler)[:80]!r}")
    if scheduler is not None and str(scheduler).startswith("tls://") and security is None:
        raise ConfigError("a tls:// scheduler needs --tls-ca-file, --tls-cert and --tls-key "
                          "(Dask's TLS settings)")
    if isinstance(connect_timeout, bool) or not isinstance(connect_timeout, (int, float)) \
            or not (connect_timeout > 0 and connect_timeout < float("inf")):
        raise ConfigError(f"connect timeout must be a finite number of seconds > 0, "
                          f"got {connect_timeout!r}")


def dask_client(workers=None, scheduler=None, connect_timeout=CONNECT_TIMEOUT, security=None):
    """``(client, cluster)``: a client of ``scheduler``, or of a new LocalCluster with
    ``workers`` single-threaded worker processes (default one per core) and no dashboard
    (``cluster`` is None for an existing scheduler)."""
    import dask
    from distributed import Client, LocalCluster
    check_scheduler(scheduler, connect_timeout, security)
    _drop_interrupted_sync_noise()
    if scheduler:
        try:
            return Client(scheduler, timeout=connect_timeout, set_as_default=False,
                          security=security), None
        except (OSError, TimeoutError, ValueError, TypeError) as exc:
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise ClusterError(f"cannot reach the Dask scheduler at {scheduler} within "
                               f"{connect_timeout:g} s ({first[:120]})") from None
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)
                                or workers < 1):
        raise ConfigError(f"workers must be an integer >= 1, got {workers!r}")
    # no dashboard, and the HTTP servers Dask starts anyway (scheduler, workers) serve no
    # route at all (no /health, /metrics or /json): nothing of the cluster is readable
    environ = dict(os.environ)
    with dask.config.set(NO_HTTP):
        cluster = LocalCluster(n_workers=workers or os.cpu_count() or 1, threads_per_worker=1,
                               processes=True, dashboard_address=None,
                               scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
                               silence_logs=logging.ERROR)
    # Dask's nanny sets its pre-spawn variables (OMP_NUM_THREADS=1, ...) in this process's
    # environment before each worker starts, and leaves them: give the caller's back (a
    # worker started again later gets them again from the nanny)
    for key in set(os.environ) - set(environ):
        del os.environ[key]
    os.environ.update(environ)
    return Client(cluster, set_as_default=False), cluster


class DaskEvaluator:
    """Every item as one Dask task, on a local or an existing cluster."""

    RETRIES = 3

    def __init__(self, system, task, workers=None, scheduler=None,
                 connect_timeout=CONNECT_TIMEOUT, security=None, *, client=None):
        self.task = task
        self.shipped, raw = pack_fmus(system)
        self.owned = client is None  # close() closes only a client of its own
        self.client, self.cluster = (dask_client(workers, scheduler, connect_timeout, security)
                                     if client is None else (client, None))
        self.n_workers = self._workers()
        self.where = f"{self.n_workers} Dask worker(s)" + (f" at {scheduler}" if scheduler else "")
        self._raw = raw
        [self.blobs] = self.client.scatter([raw], broadcast=True, hash=False)

    def __call__(self, items):
        """Results of ``items`` in order; unfinished ones are resubmitted after a worker dies.
        A signal cancels what is left and raises :class:`Interrupted` with what finished.

        The results are collected as each finishes (``as_completed``, waited for in this
        thread), not by ``client.gather``: a KeyboardInterrupt inside gather abandons its
        coroutine on the client's event loop, whose waits then fail when the futures are
        cancelled ("Task exception was never retrieved"), and loses the finished results."""
        from distributed import as_completed
        results = [None] * len(items)
        finished = set()
        todo = list(range(len(items)))
        for attempt in range(self.RETRIES + 1):
            futures = self.client.map(run_task, [self.task] * len(todo),
                                      [self.shipped] * len(todo), [self.blobs] * len(todo),
                                      [items[i] for i in todo], pure=False)
            where = {f.key: i for i, f in zip(todo, futures)}
            try:
                for f in as_completed(futures, loop=self.client.loop):
                    results[where[f.key]] = f.result()
                    finished.add(where[f.key])
                return results
            except KeyboardInterrupt:
                self.client.cancel(futures)
                raise Interrupted({i: results[i] for i in sorted(finished)}) from None
            except Exception as exc:
                left = []
                for i, f in zip(todo, futures):
                    if f.status == "finished":
                        results[i] = f.result()
                    else:
                        left.append(i)
                self.client.cancel(futures)
                text = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
                if attempt == self.RETRIES or not self._workers():
                    raise ClusterError(f"the cluster lost an evaluation ({len(left)} of "
                                       f"{len(items)} unfinished, {attempt + 1} attempt(s)): "
                                       f"{type(exc).__name__}: {text[:120]}") from None
                print(f"\nwarning: {type(exc).__name__} on the cluster ({text[:120]}); "
                      f"resubmitting {len(left)} evaluation(s) on {self._workers()} worker(s)",
                      file=sys.stderr)
                [self.blobs] = self.client.scatter([self._raw], broadcast=True, hash=False)
                todo = left
        raise AssertionError("unreachable")

    def _workers(self):
        try:
            return len(self.client.scheduler_info().get("workers", {}))
        except Exception:
            return 0

    def close(self):
        if not self.owned:
            return
        try:
            self.client.close()
        finally:
            if self.cluster is not None:
                self.cluster.close()


def evaluator(system, task, workers=None, scheduler=None, connect_timeout=CONNECT_TIMEOUT,
              security=None, *, client=None):
    """A :class:`LocalEvaluator` for ``workers=0`` without a scheduler, else a
    :class:`DaskEvaluator` (on ``client``, a :func:`dask_client` the caller keeps and closes,
    when given: many evaluators, one cluster)."""
    check_scheduler(scheduler, connect_timeout, security)
    if workers == 0 and not scheduler:
        return LocalEvaluator(system, task)
    return DaskEvaluator(system, task, workers, scheduler, connect_timeout, security, client=client)


def map_tasks(func, items, workers=None, on_result=None):
    """``[func(item) for item in items]`` in order, on a local Dask cluster of ``workers``
    processes (default one per core; 0 = in this process). ``on_result(result)`` is called
    as each finishes. The workers share this machine's files (the paper's runs read the
    project's FMUs directly). A KeyboardInterrupt cancels what is left."""
    if workers == 0:
        results = []
        for item in items:
            results.append(func(item))
            if on_result:
                on_result(results[-1])
        return results
    from distributed import as_completed
    client, cluster = dask_client(workers)
    try:
        futures = client.map(func, list(items), pure=False)
        try:
            for f in as_completed(futures, loop=client.loop):
                if on_result:
                    on_result(f.result())
            return client.gather(futures)
        except KeyboardInterrupt:
            _quiet()  # the cluster is torn down mid-work: its callbacks' complaints are noise
            client.cancel(futures)
            raise
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


class _InterruptedSyncNoise(logging.Filter):
    """Drops the one record distributed's own defect makes when a blocking call is broken
    into (Ctrl-C, SIGTERM): the cancel callback of ``distributed.utils.sync`` reads its
    ``future`` before it is bound and tornado logs that NameError, with a traceback, from
    the loop thread, while the interruption itself is handled and reported."""

    def filter(self, record):
        exc = record.exc_info[1] if record.exc_info else None
        if isinstance(exc, NameError) and exc.__traceback__ is not None:
            tb = exc.__traceback__
            while tb.tb_next is not None:
                tb = tb.tb_next
            code = tb.tb_frame.f_code
            if code.co_name == "cancel" and code.co_filename.endswith(
                    os.path.join("distributed", "utils.py")):
                return False
        return True


def _drop_interrupted_sync_noise():
    log = logging.getLogger("tornado.application")
    if not any(isinstance(f, _InterruptedSyncNoise) for f in log.filters):
        log.addFilter(_InterruptedSyncNoise())


def _quiet():
    for name in ("distributed", "tornado", "asyncio"):
        logging.getLogger(name).setLevel(logging.CRITICAL)
