"""Running a study's cases: a local process pool (default) or a Dask cluster.

:func:`run_study` is the driver: it skips the cases already finished in
``DIR/cases/`` (same fingerprint), resolves and builds the FMUs once, hands
the remaining cases to an executor, writes each case's record atomically to
``DIR/cases/<case-id>.json`` as it arrives, shows a progress bar (done,
failed, estimate to finish) and finally writes ``DIR/cases.csv`` and the
plots. A failing case is recorded with its error and the others go on.

Executors
---------
:class:`LocalExecutor`
    ``concurrent.futures.ProcessPoolExecutor`` with the ``forkserver`` start
    method (``spawn`` where there is none): worker processes forked from a
    server that has imported the libraries but never loaded an FMU, so a
    case does not pay the ~1.8 s of imports a spawned interpreter would.
    When every FMU of the study is a built-in one (``reuse_process`` in the
    specs; pythonfmu or standalone C), a worker runs case after case: it
    unpacks each FMU file once and instantiates every case's FMUs afresh
    from there (:func:`unpacked_once`), looks each standalone export up
    once (:func:`standalone_export`), and the built-in FMUs' modules, made
    to share an interpreter (unique module names, no module-level state),
    are imported once. A study with an FMU of its own keeps one fresh
    process per case (``max_tasks_per_child=1``): its FMUs never meet
    across cases. A worker
    process that dies (a crash inside an FMU) breaks the pool; the cases it
    took down with it are then re-run one per pool, so only the culprit is
    recorded as failed.
:class:`DaskExecutor`
    ``dask.distributed``: a ``Client`` to ``--scheduler ADDRESS`` or to a
    ``LocalCluster`` (one single-threaded worker process per ``--workers``)
    when no address is given. The FMU files are scattered to every worker
    once (``Client.scatter(..., broadcast=True)``) and written to a
    worker-local cache keyed by their SHA-256; cases then run in the worker
    processes, one at a time per worker. Workers must have this project
    installed (same Python environment); the study's files are not needed
    there: a case carries its complete scenario document.
"""

from __future__ import annotations

import collections
import contextlib
import copy
import hashlib
import json
import os
import socket
import stat
import sys
import tempfile
import time
import traceback
from pathlib import Path

from ridecomfort_analysis.atomic import atomic_path

__all__ = [
    "EXECUTORS",
    "DaskExecutor",
    "ExecutorError",
    "LocalExecutor",
    "case_spec",
    "load_records",
    "make_executor",
    "run_case",
    "run_study",
]

EXECUTORS = ("local", "dask")
#: cases.csv is rewritten at most this often while a study runs [s]
TABLE_INTERVAL_S = 30.0


class ExecutorError(ValueError):
    """An executor cannot be set up (bad option, unreachable scheduler)."""


def case_spec(study, case) -> dict:
    """Everything a worker needs for one case (picklable, no paths to the
    study's folder other than the scenario's own for relative references)."""
    return {
        "case_id": case.case_id,
        "index": case.index,
        "values": case.values,
        "document": case.document,
        "derived": case.derived,
        "fingerprint": case.fingerprint,
        "scenario_path": str(study.scenario_path) if study.scenario_path else None,
    }


def _base_record(spec) -> dict:
    return {
        "case_id": spec["case_id"],
        "index": spec["index"],
        "values": spec["values"],
        "derived": spec.get("derived", {}),
        "fingerprint": spec["fingerprint"],
        "status": "failed",
        "error": None,
    }


def failed_record(spec, error: str, tb: str | None = None) -> dict:
    rec = _base_record(spec)
    rec["error"] = error
    if tb:
        rec["traceback"] = tb
    return rec


# --- what a worker process prepares once -------------------------------------------------------

#: per process (a pool's worker runs case after case): every FMU file unpacked once,
#: ``{(file, stamp): folder}``, and every standalone export looked up once, ``{(fmu, values): (file, stamp)}``
_UNPACKED: dict = {}
_EXPORTS: dict = {}
_WORKER_FOLDER: list = []


def _worker_folder() -> Path:
    """This process's folder for unpacked FMUs, removed when it exits
    (``multiprocessing.util.Finalize``: in a pool's worker process and in a
    main process alike)."""
    if not _WORKER_FOLDER:
        import shutil
        from multiprocessing.util import Finalize

        folder = tempfile.mkdtemp(prefix="ridecomfort-worker-")
        Finalize(None, shutil.rmtree, args=(folder,), kwargs={"ignore_errors": True}, exitpriority=0)
        _WORKER_FOLDER.append(Path(folder))
    return _WORKER_FOLDER[0]


def unpacked_once(paths: dict) -> dict:
    """``{instance: folder}``: each FMU file of ``paths`` (instance -> file)
    unpacked once in this process and instantiated from there by every later
    case (FMI lets any number of instances share one unpacked FMU): a
    standalone FMU in its shared, checked folder
    (:func:`orchestrator.apps.run._shared_unpacked`), any other in this process's
    own folder (:func:`_worker_folder`). A file that changed since (another
    stamp) is unpacked again."""
    from fmpy import extract

    from orchestrator.apps.run import _shared_unpacked
    from orchestrator.engine.files import file_stamp

    out = {}
    for name, path in paths.items():
        key = (str(Path(path).resolve()), file_stamp(path))
        folder = _UNPACKED.get(key)
        if folder is None or not (folder / "modelDescription.xml").is_file():
            folder = _shared_unpacked({name: path}).get(name)
            if folder is None:
                folder = Path(tempfile.mkdtemp(prefix=f"{Path(path).stem}-", dir=_worker_folder()))
                extract(str(path), unzipdir=str(folder))
            else:
                _keep_loaded(Path(folder))
            _UNPACKED[key] = folder = Path(folder)
        elif folder in _LOADED:
            _LOADED.move_to_end(folder)
        out[name] = folder
    return out


#: the standalone binaries this process keeps loaded (``{unpacked folder: library}``, the last used at the
#: end): the C runtime shares an export's step matrices between its instances in a process
#: (``fmus/standalone/rc_runtime.c``), which lasts only while the library stays loaded, and FMPy unloads it
#: with every instance; a handle of this process's own keeps it, for the :data:`KEEP_LOADED` last used (a
#: sweep's vehicle and occupant: every case; its roads come and go)
_LOADED: collections.OrderedDict = collections.OrderedDict()
KEEP_LOADED = 8


def _keep_loaded(folder: Path) -> None:
    """Load the standalone FMU binary unpacked in ``folder`` once more and
    keep it (:data:`_LOADED`); the least recently used beyond
    :data:`KEEP_LOADED` is unloaded (its handle closed: instances hold their
    own)."""
    import _ctypes
    import ctypes

    from fmpy import platform, sharedLibraryExtension

    libraries = sorted((folder / "binaries" / platform).glob(f"*{sharedLibraryExtension}"))
    if len(libraries) != 1 or folder in _LOADED:
        return
    try:
        _LOADED[folder] = ctypes.CDLL(str(libraries[0]))
    except OSError:
        return  # loaded again by the instance, which says why it cannot be
    while len(_LOADED) > KEEP_LOADED:
        old = next(iter(_LOADED))
        _ctypes.dlclose(_LOADED.pop(old)._handle)


def standalone_export(fmu: str, values: dict) -> Path:
    """The standalone export of built-in FMU ``fmu`` for ``values``
    (:func:`orchestrator.fmubuild.standalone.fmu_path`, exported here if missing),
    looked up once per process: the next case with the same values takes
    the same file unless it changed since (another stamp)."""
    from orchestrator.apps.study import _canon
    from orchestrator.engine.files import file_stamp
    from orchestrator.fmubuild import standalone

    key = (fmu, _canon(values))
    hit = _EXPORTS.get(key)
    if hit is not None and file_stamp(hit[0]) == hit[1]:
        return hit[0]
    path = standalone.fmu_path(fmu, values, in_process=True)
    _EXPORTS[key] = (path, file_stamp(path))
    return path


def _inputs_folder() -> Path | None:
    """Where a standalone sweep's case writes its scaled occupant parameter
    set (:func:`orchestrator.apps.study.apply_occupant_scale`): a private folder
    beside the export cache, so that one scaled set has one path in every
    case, worker and run and is exported once (an export is keyed by its
    values, the set's path among them); ``None`` (the case's temporary
    folder) when that folder cannot be made private."""
    from orchestrator.engine.files import make_private_folder
    from orchestrator.fmubuild.standalone import default_out_dir

    folder = default_out_dir() / "inputs"
    return folder if make_private_folder(folder) else None


def run_case(spec: dict, fmu_files: dict) -> dict:
    """Co-simulate one case and evaluate ISO 2631-1; never raises (a
    failure is returned as a record with ``status = "failed"``).

    ``fmu_files`` maps each FMU reference of the scenario (a built-in name
    or an FMU path as the scenario parser resolved it) to a local file."""
    from orchestrator.apps import scenario as scn
    from orchestrator.apps.run import EvaluationError, case_evaluation, simulate
    from orchestrator.apps.study import apply_occupant_scale, occupant_scale_factors

    t0 = time.perf_counter()
    c0 = time.process_time()
    rec = _base_record(spec)
    rec.update(host=socket.gethostname(), pid=os.getpid(), started_unix_s=time.time())
    try:
        sc = scn.parse(copy.deepcopy(spec["document"]), spec.get("scenario_path"))
        with contextlib.ExitStack() as stack:  # a temporary folder only for a case that needs one
            folder = _inputs_folder() if spec.get("standalone") else None
            if folder is None and occupant_scale_factors(spec.get("derived", {})):
                folder = stack.enter_context(tempfile.TemporaryDirectory(prefix="ridecomfort-case-"))
            apply_occupant_scale(sc, spec.get("derived", {}), folder)
            missing = sorted({e.fmu for e in sc.fmus.values()} - set(fmu_files))
            if missing:
                raise FileNotFoundError(f"no FMU file was provided for {', '.join(missing)}")
            paths = {n: Path(fmu_files[e.fmu]) for n, e in sc.fmus.items()}
            if spec.get("standalone"):  # built-in FMUs as standalone C FMUs for this case's values (cached)
                from orchestrator.fmubuild import standalone

                why = standalone.scenario_problem(sc)
                if why:
                    raise ValueError(why)
                exported = [
                    n for n, e in sc.fmus.items() if e.fmu in scn.BUILTIN_FMUS and e.fmu not in standalone.NOT_EXPORTED
                ]
                for n in exported:
                    e = sc.fmus[n]
                    paths[n] = standalone_export(e.fmu, standalone.export_values(e.fmu, e.parameters, sc.step))
                rec["standalone_fmus"] = {n: paths[n].name for n in exported}
            res = simulate(sc, paths, progress=False, echo=False, unzipdirs=unpacked_once(paths))
        rec["steps"] = res.steps
        rec["simulation_wall_time_s"] = res.wall_time
        msgs = {n: [m for m in ms if m[0] != "OK"] for n, ms in (res.messages or {}).items()}
        rec["messages"] = {n: ms for n, ms in msgs.items() if ms}
        if not res.complete:
            rec["error"] = f"co-simulation incomplete: {res.error}"
        else:
            try:
                rec.update(case_evaluation(sc, res))
                rec["status"] = "ok"
            except EvaluationError as exc:
                rec["iso2631"] = {"error": str(exc)}
                rec["error"] = f"ISO 2631-1 evaluation: {exc}"
    except Exception as exc:  # noqa: BLE001 - recorded, the study goes on
        rec["error"] = f"{type(exc).__name__}: {exc}"
        rec["traceback"] = traceback.format_exc()
    rec["wall_time_s"] = time.perf_counter() - t0
    rec["cpu_time_s"] = time.process_time() - c0
    return rec


# --- executors ---------------------------------------------------------------------------------


#: modules the fork server imports once, so that a case process starts without paying
#: for them (about 1.8 s per process, mostly scipy.signal, when spawned): the evaluation's lazy imports through
#: :mod:`orchestrator.apps.case_preload`, which imports whatever the evaluation imports now
PRELOAD = [
    "numpy",
    "orchestrator.apps.case_preload",  # what the ISO 2631-1 evaluation imports on first use
    "fmpy.fmi2",
    "fmpy.validation",  # and lxml: read_model_description imports them on its first call
    "lxml.etree",
    "uuid",
    "ridecomfort_analysis.iso2631",
    "ridecomfort_analysis.params",
    "ridecomfort_core.road",
    "orchestrator.engine.fmilog",
    "orchestrator.apps.run",
    "orchestrator.apps.study",
    "orchestrator.apps.executors",
    "orchestrator.engine.native_loop",
    "orchestrator.fmubuild.standalone",  # sweep --standalone: every case looks up its exports
]


def _local_task(runner, spec, fmu_files, environ):
    """Run in a case process: take the environment the driver has now (a
    forked server's copy dates from when the server started)."""
    os.environ.clear()
    os.environ.update(environ)
    return runner(spec, fmu_files)


#: one thread per numerical library in a case process: the pool is the parallelism
#: (the same variables dask's Nanny sets for its workers)
SINGLE_THREAD_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


@contextlib.contextmanager
def _environ(values):
    """Set environment variables (those not set already) for the processes
    started inside the block; restore afterwards."""
    added = {k: v for k, v in values.items() if k not in os.environ}
    os.environ.update(added)
    try:
        yield
    finally:
        for k in added:
            os.environ.pop(k, None)


class LocalExecutor:
    """Cases on ``workers`` processes at a time.

    ``start_method``: ``"forkserver"`` (default on POSIX: every worker
    process is forked from a server that has imported :data:`PRELOAD` and
    never loaded an FMU) or ``"spawn"`` (a new interpreter per process; the
    default elsewhere). A worker process runs case after case when every
    spec says ``reuse_process`` (every FMU a built-in one: nothing of a case
    outlives it but the closed instances and the modules of the built-in
    FMUs); otherwise ``max_tasks_per_child=1``: no process runs two cases."""

    name = "local"

    def __init__(self, workers: int | None = None, start_method: str | None = None):
        import multiprocessing

        self.workers = int(workers or os.cpu_count() or 1)
        if self.workers < 1:
            raise ValueError(f"--workers must be at least 1, got {workers}")
        methods = multiprocessing.get_all_start_methods()
        self.start_method = start_method or ("forkserver" if "forkserver" in methods else "spawn")
        if self.start_method not in ("forkserver", "spawn") or self.start_method not in methods:
            raise ValueError(
                f"start method must be one of {', '.join(m for m in ('forkserver', 'spawn') if m in methods)}, "
                f"got {self.start_method!r}"
            )

    def describe(self) -> str:
        return (
            f"local process pool, {self.workers} worker(s), {self.start_method}, case after case per process "
            "(built-in FMUs only; one case per process with FMUs of the study's own)"
        )

    def _context(self):
        import multiprocessing

        ctx = multiprocessing.get_context(self.start_method)
        if self.start_method == "forkserver":
            ctx.set_forkserver_preload(PRELOAD)
        return ctx

    def prepare(self):
        """Start the fork server now (it imports :data:`PRELOAD` while the
        driver resolves and copies the FMUs); a no-op for ``spawn`` or when
        it runs already."""
        if self.start_method == "forkserver":
            import multiprocessing.forkserver

            self._context()
            with _environ(SINGLE_THREAD_ENV):
                multiprocessing.forkserver.ensure_running()

    def run(self, runner, specs, fmu_files):
        """Yield one record per spec, as they finish."""
        with _environ(SINGLE_THREAD_ENV):
            yield from self._run(runner, specs, fmu_files)

    def _run(self, runner, specs, fmu_files):
        from concurrent.futures import ProcessPoolExecutor, as_completed
        from concurrent.futures.process import BrokenProcessPool

        ctx = self._context()
        broken = []
        # a worker runs case after case when every FMU is a built-in one, else one case per process
        per_child = None if specs and all(s.get("reuse_process") for s in specs) else 1
        pool = ProcessPoolExecutor(
            max_workers=min(self.workers, max(1, len(specs))), mp_context=ctx, max_tasks_per_child=per_child
        )
        try:
            env = dict(os.environ)
            futs = {pool.submit(_local_task, runner, s, fmu_files, env): s for s in specs}
            for f in as_completed(futs):
                s = futs[f]
                try:
                    yield f.result()
                except BrokenProcessPool:
                    broken.append(s)
                except Exception as exc:  # noqa: BLE001 - e.g. an unpicklable result
                    yield failed_record(s, f"{type(exc).__name__}: {exc}", traceback.format_exc())
        except BaseException:
            # cases not started are cancelled; running ones end (on Ctrl-C they get SIGINT too).
            # wait=True: with max_tasks_per_child, wait=False races in CPython 3.11's pool manager
            pool.shutdown(wait=True, cancel_futures=True)
            raise
        pool.shutdown(wait=True)
        # a dead worker process takes every pending case with it: re-run those alone
        for s in sorted(broken, key=lambda s: s["index"]):
            with ProcessPoolExecutor(max_workers=1, mp_context=ctx) as solo:
                try:
                    yield solo.submit(_local_task, runner, s, fmu_files, dict(os.environ)).result()
                except BrokenProcessPool:
                    yield failed_record(
                        s, "the worker process running this case died (a crash in an FMU or the interpreter); no result"
                    )
                except Exception as exc:  # noqa: BLE001
                    yield failed_record(s, f"{type(exc).__name__}: {exc}", traceback.format_exc())

    def close(self):
        pass


def _materialise(payload: dict, folder=None) -> dict:
    """Write scattered FMU bytes to a worker-local cache (once per content
    hash) and return ``{reference: local path}``."""
    if folder is None:
        try:
            from distributed import get_worker

            folder = Path(get_worker().local_directory)
        except (ImportError, ValueError):
            folder = Path(tempfile.gettempdir())
    cache = Path(folder) / "ridecomfort-fmus"
    cache.mkdir(parents=True, exist_ok=True)
    out = {}
    for ref, (name, digest, data) in payload.items():
        path = cache / digest[:16] / name
        if not path.exists():
            with atomic_path(path) as tmp:
                tmp.write_bytes(data)
        out[ref] = str(path)
    return out


def _dask_task(runner, spec, payload):
    return runner(spec, _materialise(payload))


async def _identity(address: str, timeout: float):
    from distributed.comm import connect

    comm = await connect(address, timeout=timeout)
    try:
        await comm.write({"op": "identity", "reply": True})
        return await comm.read()
    finally:
        comm.abort()


def _probe_scheduler(address: str, timeout: float) -> None:
    """:class:`ExecutorError` unless a Dask scheduler at ``address`` answers
    Dask's ``identity`` request within ``timeout`` seconds, the whole
    exchange included: a TCP service that accepts and stays silent made the
    client wait without end, one that answers something else raised from
    deep inside the protocol (a MemoryError for a made-up frame length)."""
    import asyncio

    hint = "start one with 'dask scheduler' or leave --scheduler out for a LocalCluster"
    try:
        reply = asyncio.run(asyncio.wait_for(_identity(address, timeout), timeout + 2.0))
    except TimeoutError:
        raise ExecutorError(
            f"--scheduler {address}: nothing answered as a Dask scheduler within {timeout + 2.0:g} s; {hint}"
        ) from None
    except OSError as exc:  # refused, unreachable, reset or closed (distributed's CommClosedError is one)
        text = str(exc).splitlines()[0][:200] if str(exc) else ""
        raise ExecutorError(
            f"--scheduler {address}: cannot reach a Dask scheduler there within {timeout:g} s "
            f"({type(exc).__name__}: {text}); {hint}"
        ) from None
    except Exception as exc:  # noqa: BLE001 - connected, but the reply is not Dask's (a frame of exabytes ...)
        raise ExecutorError(
            f"--scheduler {address}: a service answers there, but not in Dask's protocol (its reply could not be "
            f"read as one: {type(exc).__name__}); is it the scheduler's port (8786 by default)? {hint}"
        ) from None
    if not isinstance(reply, dict) or reply.get("type") != "Scheduler":
        kind = reply.get("type") if isinstance(reply, dict) else type(reply).__name__
        raise ExecutorError(
            f"--scheduler {address}: the service there answers, but as {kind!r}, not as a Dask scheduler"
        )


class DaskExecutor:
    """Cases as ``dask.distributed`` tasks on a cluster or a LocalCluster."""

    name = "dask"

    def __init__(self, workers: int | None = None, scheduler: str | None = None, timeout: float = 20.0):
        self.scheduler = scheduler
        self.timeout = float(timeout)
        self.workers = int(workers or os.cpu_count() or 1)
        if self.workers < 1:
            raise ValueError(f"--workers must be at least 1, got {workers}")
        self._client = None
        self._cluster = None

    def describe(self) -> str:
        if self.scheduler:
            return f"dask.distributed cluster at {self.scheduler}"
        return f"dask.distributed LocalCluster, {self.workers} single-threaded worker process(es)"

    def client(self):
        if self._client is None:
            import logging

            from distributed import Client, LocalCluster

            if self.scheduler:
                _probe_scheduler(self.scheduler, self.timeout)  # a Dask scheduler answers there, in bounded time
                try:
                    self._client = Client(self.scheduler, timeout=f"{self.timeout}s")
                except (OSError, ValueError) as exc:
                    raise ExecutorError(
                        f"--scheduler {self.scheduler}: cannot reach a Dask scheduler there within "
                        f"{self.timeout:g} s ({type(exc).__name__}: {exc}); start one with "
                        "'dask scheduler' or leave --scheduler out for a LocalCluster"
                    ) from None
            else:
                import dask

                # A co-simulation crosses the GIL on every FMI call, and every wake-up of a worker's own
                # threads takes the GIL from it. The statistical profiler samples every 10 ms (off:
                # measured 0.85 s vs 0.66 s per case with 2 workers); the event-loop health tick runs every
                # 20 ms, the memory monitor every 100 ms and the system monitor every 500 ms (slowed to 200
                # ms, 1 s and 2 s: 0.78 -> 0.69 s per case, 130 -> 147 cases/min with 2 workers; they only
                # feed diagnostics, the dashboard and memory limits). For our own LocalCluster only.
                with dask.config.set(
                    {
                        "distributed.worker.profile.enabled": False,
                        "distributed.admin.tick.interval": "200ms",
                        "distributed.worker.memory.monitor-interval": "1s",
                        "distributed.admin.system-monitor.interval": "2s",
                    }
                ):
                    self._cluster = LocalCluster(
                        n_workers=self.workers,
                        threads_per_worker=1,
                        processes=True,
                        dashboard_address=":0",
                        silence_logs=logging.ERROR,
                    )
                self._client = Client(self._cluster)
        return self._client

    def run(self, runner, specs, fmu_files):
        from distributed import as_completed

        client = self.client()
        payload = {}
        for ref, path in fmu_files.items():
            data = Path(path).read_bytes()
            payload[ref] = (Path(path).name, hashlib.sha256(data).hexdigest(), data)
        [shipped] = client.scatter([payload], broadcast=True)  # FMUs to every worker, once
        futs = {
            client.submit(
                _dask_task, runner, s, shipped, pure=False, key=f"case-{s['case_id']}-{os.urandom(4).hex()}"
            ): s
            for s in specs
        }
        try:
            for f in as_completed(list(futs)):
                s = futs[f]
                try:
                    rec = f.result()
                except Exception as exc:  # noqa: BLE001 - e.g. KilledWorker
                    rec = failed_record(s, f"{type(exc).__name__}: {exc}")
                f.release()
                yield rec
        except BaseException:
            client.cancel(list(futs))
            raise

    def close(self):
        if self._client is not None:
            self._client.close()
            self._client = None
        if self._cluster is not None:
            self._cluster.close()
            self._cluster = None


def make_executor(kind: str = "local", workers: int | None = None, scheduler: str | None = None):
    if kind not in EXECUTORS:
        raise ExecutorError(f"--executor must be one of {', '.join(EXECUTORS)}, got {kind!r}")
    if scheduler and kind != "dask":
        raise ExecutorError("--scheduler needs --executor dask")
    if workers is not None and workers < 1:
        raise ValueError(f"--workers must be at least 1, got {workers}")
    return LocalExecutor(workers) if kind == "local" else DaskExecutor(workers, scheduler)


# --- the driver ---------------------------------------------------------------------------------


#: the key of a case record that holds the SHA-256 of the rest of it (:func:`seal_record`)
RECORD_DIGEST = "record_sha256"


def _plain_body(rec: dict) -> dict:
    """A record without :data:`RECORD_DIGEST` as JSON values
    (``common.to_jsonable``: keys strings, numpy values Python ones, a
    non-finite float ``None``): what reading its JSON text back gives."""
    from orchestrator.apps.common import to_jsonable

    return to_jsonable({k: v for k, v in rec.items() if k != RECORD_DIGEST})


def _digest_of(body: dict) -> str:
    return hashlib.sha256(json.dumps(body, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


def _record_digest(rec: dict) -> str:
    """SHA-256 of a record as JSON (without :data:`RECORD_DIGEST`), keys
    sorted: the same for the record written and the one read back."""
    return _digest_of(_plain_body(rec))


def seal_record(rec: dict) -> dict:
    """``rec`` with the SHA-256 of its content under :data:`RECORD_DIGEST`,
    as the sweep writes it to ``cases/<id>.json``."""
    return {**rec, RECORD_DIGEST: _record_digest(rec)}


def sealed_text(rec: dict) -> tuple:
    """``(digest, text)``: :func:`seal_record`'s digest of ``rec`` and the
    sealed record's JSON text as the sweep writes it (``common.dumps``, one
    line), from one conversion of the record (a standalone case's record is
    60 KB: converting, encoding and decoding it again cost the driver more
    per case than a case's stepping)."""
    body = _plain_body(rec)
    digest = _digest_of(body)
    body[RECORD_DIGEST] = digest
    return digest, json.dumps(body)


def record_intact(rec: dict) -> bool:
    """True if a case record read back has the content it was written with
    (:func:`seal_record`): an edited record (a value changed by hand, a
    record of another sweep copied in) or one written without the digest
    is not reused on resume but run again. Not proof against a forger who
    recomputes the digest: it finds edits, as the fingerprint finds a
    changed case."""
    return isinstance(rec.get(RECORD_DIGEST), str) and rec[RECORD_DIGEST] == _record_digest(rec)


def load_records(out_dir) -> dict:
    """``{case_id: record}`` of every readable ``cases/*.json``."""
    out = {}
    folder = Path(out_dir) / "cases"
    if not folder.is_dir():
        return out
    for p in sorted(folder.glob("*.json")):
        try:
            rec = json.loads(p.read_text())
        except (OSError, ValueError):
            continue
        if isinstance(rec, dict) and "case_id" in rec:
            out[rec["case_id"]] = rec
    return out


def resolve_study_fmus(study, cases) -> dict:
    """Build every built-in FMU the cases use (once) and return
    ``{reference: path}`` for every FMU reference."""
    from orchestrator.apps import scenario as scn
    from orchestrator.apps.study import case_scenario

    refs = set()
    for c in cases:  # the references found when the study was checked; a case made otherwise is parsed here
        refs |= set(c.fmu_refs or (e.fmu for e in case_scenario(study, c).fmus.values()))
    builtin = sorted(r for r in refs if r in scn.BUILTIN_FMUS)
    out = {}
    if builtin:
        from orchestrator.fmubuild import builder

        out.update({k: str(v) for k, v in builder.build(builtin).items()})
    for r in sorted(refs - set(builtin)):
        if not Path(r).is_file():
            raise FileNotFoundError(f"FMU {r} used by the study does not exist")
        out[r] = str(Path(r).resolve())
    return out


def _is_copy(path: Path, sha256: str) -> bool:
    """True if ``path`` is a regular file (not a symbolic link) whose
    content has the SHA-256 ``sha256``."""
    try:
        if not path.parent.is_dir() or path.parent.is_symlink() or not stat.S_ISREG(os.lstat(path).st_mode):
            return False
        return hashlib.sha256(path.read_bytes()).hexdigest() == sha256
    except OSError:
        return False


def snapshot_fmus(fmu_files: dict, out_dir) -> tuple:
    """Copy the FMUs into ``out_dir/fmus/<sha256[:16]>/`` so that every case
    of a run uses the same files even if ``build/fmus`` is rebuilt meanwhile;
    returns ``({reference: copied path}, {reference: sha256[:16]})``."""
    import shutil

    paths, digests = {}, {}
    for ref, path in fmu_files.items():
        data = Path(path).read_bytes()
        digest = hashlib.sha256(data).hexdigest()[:16]
        dest = Path(out_dir) / "fmus" / digest / Path(path).name
        if not _is_copy(dest, hashlib.sha256(data).hexdigest()):  # a planted or changed copy is replaced
            dest.parent.mkdir(parents=True, exist_ok=True)
            if dest.parent.is_symlink():
                raise OSError(f"{dest.parent} is a symbolic link; the FMU snapshot is not written through it")
            tmp = dest.with_name(f".{dest.name}.{os.getpid()}.tmp")
            shutil.copyfile(path, tmp)
            os.replace(tmp, dest)
        paths[ref], digests[ref] = str(dest.resolve()), digest
    return paths, digests


def run_study(
    study,
    out_dir,
    executor=None,
    retry_failed: bool = False,
    progress: bool = True,
    runner=run_case,
    fmu_files=None,
    plots: bool = True,
    standalone: bool = False,
) -> dict:
    """Run every unfinished case of ``study`` and write the results into
    ``out_dir``; returns a summary (counts, wall time, files).

    A case is finished when ``cases/<id>.json`` holds a record with the
    case's fingerprint and status ``ok`` (or ``failed``, unless
    ``retry_failed``) whose content is the one written (:func:`record_intact`:
    an edited record is run again, and a note on stderr and the summary's
    ``changed_records_run_again`` name it). ``runner(spec, fmu_files) -> record`` runs one case
    (default :func:`run_case`); ``fmu_files`` overrides FMU resolution.
    ``standalone``: each case runs the built-in FMUs as standalone C FMUs
    exported for its values where it runs (:func:`orchestrator.fmubuild.standalone.fmu_path`,
    cached; the record names them under ``standalone_fmus``).

    The FMUs are copied into ``out_dir/fmus/`` first (:func:`snapshot_fmus`)
    and each record names the SHA-256 of the FMUs it ran with; the summary's
    ``fmu_sets`` counts the different sets among the finished cases (more
    than 1 after a resume across an FMU rebuild).

    ``out_dir`` is claimed for the run (:class:`ridecomfort_analysis.outputs.OutputFolder`):
    a second sweep into it meanwhile is refused, as is a folder holding files
    ridecomfort did not write (a resume finds its own folder's mark)."""
    from ridecomfort_analysis.outputs import OutputFolder

    out = Path(out_dir)
    with OutputFolder(out, "sweep", "sweep output folder") as folder:  # one sweep at a time, only into its own
        folder.subfolder(
            "cases"
        )  # real folders, not links out of it (ridecomfort_analysis.outputs.OutputFolder.subfolder)
        folder.subfolder("fmus")
        return _run_study(study, out, executor, retry_failed, progress, runner, fmu_files, plots, standalone)


def _run_study(study, out, executor, retry_failed, progress, runner, fmu_files, plots, standalone=False) -> dict:
    from orchestrator.apps.common import dumps
    from orchestrator.apps.study import plot_study, write_table
    from ridecomfort_analysis.atomic import atomic_write_text

    executor = executor or LocalExecutor()
    atomic_write_text(
        out / "study.json",
        dumps(
            {
                "title": study.title,
                "path": str(study.path) if study.path else None,
                "document": study.raw,
                "mode": study.mode,
                "parameters": study.parameters,
                "cases": [
                    {"case_id": c.case_id, "values": c.values, "fingerprint": c.fingerprint} for c in study.cases
                ],
            },
            indent=1,
        ),
    )
    records = load_records(out)
    done, todo, changed = {}, [], []
    for c in study.cases:
        rec = records.get(c.case_id)
        finished = (
            rec
            and rec.get("fingerprint") == c.fingerprint
            and (rec.get("status") == "ok" or (rec.get("status") == "failed" and not retry_failed))
        )
        if finished and not record_intact(rec):  # edited since the sweep wrote it: never copied into the table
            changed.append(c.case_id)
            finished = False
        if finished:
            done[c.case_id] = rec
        else:
            todo.append(c)
    if changed:
        shown = ", ".join(changed[:10]) + (f" and {len(changed) - 10} more" if len(changed) > 10 else "")
        print(
            f"note: the record of case {shown} in {out / 'cases'} is not the one this sweep wrote (changed since, "
            "or written without its digest): run again",
            file=sys.stderr,
        )
    skipped = len(done)
    t0 = time.perf_counter()
    n_ok = n_failed = 0
    last_table = t0
    bar = None
    interrupted = False
    try:
        if todo:
            if hasattr(executor, "prepare"):
                executor.prepare()
            if fmu_files is None:
                fmu_files = resolve_study_fmus(study, todo)
            fmu_files, digests = snapshot_fmus(fmu_files, out)
            from orchestrator.apps.scenario import BUILTIN_FMUS

            # every FMU a built-in one (pythonfmu or its standalone C export): a worker runs case after case
            reuse = bool(fmu_files) and all(r in BUILTIN_FMUS for r in fmu_files)
            specs = [{**case_spec(study, c), "standalone": bool(standalone), "reuse_process": reuse} for c in todo]
            if progress:
                from tqdm.auto import tqdm  # a widget in Jupyter, text elsewhere

                bar = tqdm(total=len(todo), desc=study.title[:40], unit="case", file=sys.stderr, dynamic_ncols=True)
                bar.set_postfix(ok=0, failed=0, skipped=skipped)
            for rec in executor.run(runner, specs, fmu_files):
                rec["executor"] = executor.name
                rec["fmus"] = digests
                digest, text = sealed_text(rec)
                rec[RECORD_DIGEST] = digest
                # compact: json.dumps with an indent runs its pure-Python encoder, ~3x slower on a record
                atomic_write_text(out / "cases" / f"{rec['case_id']}.json", text)
                done[rec["case_id"]] = rec
                if rec.get("status") == "ok":
                    n_ok += 1
                else:
                    n_failed += 1
                    if bar is not None:
                        bar.write(f"case {rec['case_id']} failed: {str(rec.get('error'))[:300]}")
                if bar is not None:
                    bar.set_postfix(ok=n_ok, failed=n_failed, skipped=skipped)
                    bar.update(1)
                if time.perf_counter() - last_table > TABLE_INTERVAL_S:  # a long study's table as it grows
                    write_table(study, done, out)
                    last_table = time.perf_counter()
    except BaseException:  # Ctrl-C, a lost cluster...: keep what finished, write the table, re-raise
        interrupted = True
        raise
    finally:
        if bar is not None:
            bar.close()
        executor.close()
        table = write_table(study, done, out)
        summary = {
            "title": study.title,
            "cases": len(study.cases),
            "skipped": skipped,
            "changed_records_run_again": changed,
            "ran": n_ok + n_failed,
            "ok_this_run": n_ok,
            "failed_this_run": n_failed,
            "ok": sum(r.get("status") == "ok" for r in done.values()),
            "failed": sum(r.get("status") != "ok" for r in done.values()),
            "pending": len(study.cases) - len(done),
            "wall_time_s": time.perf_counter() - t0,
            "executor": executor.describe(),
            "interrupted": interrupted,
            "table": str(table),
            "fmu_sets": len({json.dumps(r.get("fmus"), sort_keys=True) for r in done.values() if r.get("fmus")}),
        }
        summary["plots"] = (
            [str(p) for p in plot_study(study, out)] if plots and summary["ok"] and not interrupted else []
        )
        atomic_write_text(out / "sweep_summary.json", dumps(summary, indent=1))
    return summary
