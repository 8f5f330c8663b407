"""Independent pieces of work (a run's figures) drawn in forked child
processes while the parent goes on with its own.

:class:`ForkedJobs` runs each submitted callable in a child made by
``os.fork`` (Linux only: a copy of the parent's memory, nothing pickled or
re-imported), at most ``workers`` at a time. A child's exception reaches
the parent when it waits (:meth:`ForkedJobs.wait`), as the same exception
where it can be pickled; the other jobs finish first, so what they wrote
is complete. Where there is no ``fork`` (or one worker), the jobs run in
the parent, in order, when it waits: the same results and the same errors,
one after another.

A child writes its files atomically itself and leaves by ``os._exit``: it
flushes none of the parent's buffers and runs none of its exit handlers.
SIGTERM in a child is a ``KeyboardInterrupt``, so a child stopped by
:meth:`ForkedJobs.terminate` (the parent interrupted) removes its temporary
file on the way out.

:class:`ForkedHelper` is a child forked early that gets ready for such jobs
(imports matplotlib, say) while the parent does other work, on a CPU the
parent leaves idle, then runs the jobs the parent sends it, each in a child
of its own, as :class:`ForkedJobs` does; what they need travels pickled
through a pipe (a value needed by several jobs once, :meth:`ForkedHelper.keep`).
"""

from __future__ import annotations

import contextlib
import functools
import os
import pickle
import signal
import sys
import warnings

__all__ = ["ForkedHelper", "ForkedJobs", "Kept", "can_fork", "usable_cpus"]


def can_fork() -> bool:
    """Whether :class:`ForkedJobs` runs jobs in child processes here (Linux
    with ``os.fork``; macOS's system libraries do not survive a fork)."""
    return hasattr(os, "fork") and sys.platform.startswith("linux")


def usable_cpus() -> int:
    """The CPUs this process may run on."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def _as_child(held=None) -> None:
    """In a forked child: Ctrl-C and SIGTERM as ``KeyboardInterrupt`` (not
    the parent's handlers, which it inherited); then the signals
    :func:`_signals_held` held are let through (``held``: the mask before)."""
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, _interrupt)
    if held is not None:
        signal.pthread_sigmask(signal.SIG_SETMASK, held)


@contextlib.contextmanager
def _signals_held():
    """SIGINT and SIGTERM held back (blocked; delivered when let through)
    while a child is forked and counted: one that came in between would
    leave a child nobody stops. Gives the signal mask before (``None``
    where signals cannot be blocked, or off the main thread)."""
    import threading

    if not hasattr(signal, "pthread_sigmask") or threading.current_thread() is not threading.main_thread():
        yield None
        return
    before = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
    try:
        yield before
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, before)


def _failure(label: str, exc: BaseException) -> bytes:
    """An exception as sent to the parent: pickled where it can be, and its text."""
    try:
        pickled = pickle.dumps(exc)
    except Exception:  # noqa: BLE001 - an exception that does not pickle: its text only
        pickled = None
    return pickle.dumps({"text": f"{type(exc).__name__}: {exc}", "exception": pickled})


def _rebuilt(label: str, sent: dict) -> BaseException:
    """The exception :func:`_failure` sent: rebuilt, or a ``RuntimeError`` with its text."""
    try:
        return pickle.loads(sent["exception"])
    except Exception:  # noqa: BLE001 - not pickled, or its class cannot be rebuilt here: its text
        return RuntimeError(f"{label}: {sent['text']}")


def _write_all(fd: int, data: bytes) -> None:
    view = memoryview(data)
    while view:
        view = view[os.write(fd, view) :]


def _send(fd: int, obj) -> None:
    """One message: its length (8 bytes) and the pickle."""
    data = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    _write_all(fd, len(data).to_bytes(8, "little") + data)


def _read_exactly(fd: int, n: int) -> bytes | None:
    chunks, got = [], 0
    while got < n:
        chunk = os.read(fd, min(n - got, 1 << 20))
        if not chunk:
            return None
        chunks.append(chunk)
        got += len(chunk)
    return b"".join(chunks)


def _receive(fd: int):
    """The next message of :func:`_send`; ``EOFError`` when the other end closed."""
    head = _read_exactly(fd, 8)
    data = None if head is None else _read_exactly(fd, int.from_bytes(head, "little"))
    if data is None:
        raise EOFError
    return pickle.loads(data)


class ForkedJobs:
    """Callables run in forked children, at most ``workers`` at a time
    (default: the CPUs this process may use); a context manager that, on an
    exception in the parent, stops and reaps every child it started.

    Parameters
    ----------
    workers : int, optional
        Children at a time; 1, or a platform without fork (:func:`can_fork`):
        the jobs run in the parent when it waits.
    """

    def __init__(self, workers: int | None = None):
        if workers is None:
            workers = usable_cpus()
        self.workers = max(1, int(workers))
        self.forked = self.workers > 1 and can_fork()
        self._queued = []  # (label, fn) to run in the parent (no fork)
        self._running = {}  # read end of a child's pipe -> (pid, label)
        self._errors = []
        self._kept = {}

    def __enter__(self):
        return self

    def __exit__(self, kind, exc, tb):
        if kind is not None:
            self.terminate()
        return False

    def keep(self, name: str, value) -> None:
        """``value``, for the jobs whose arguments hold ``Kept(name)`` (as
        :meth:`ForkedHelper.keep`; here nothing travels, the children share it)."""
        self._kept[name] = value

    def submit(self, label: str, fn, *args) -> None:
        """Run ``fn(*args)`` (its result is dropped: it writes what it makes)
        in a child, once fewer than ``workers`` run (where no child can be
        made, in the parent when it waits); ``label`` names it in an error;
        an argument :class:`Kept` is the value :meth:`keep` holds."""
        if args:
            args = [self._kept[a.name] if isinstance(a, Kept) else a for a in args]
            fn = functools.partial(fn, *args)
        if not self.forked:
            self._queued.append((label, fn))
            return
        while len(self._running) >= self.workers:
            self._reap_one()
        read, write = os.pipe()
        sys.stdout.flush()
        sys.stderr.flush()
        with _signals_held() as held:  # a Ctrl-C, a SIGTERM comes after the child is counted, not before
            try:
                with warnings.catch_warnings():  # Python 3.12+ warns of a fork with threads (tqdm's idle monitor)
                    warnings.simplefilter("ignore", DeprecationWarning)
                    pid = os.fork()
            except OSError:  # no process to be had (a process limit, no memory): the job runs here when waited for
                os.close(read)
                os.close(write)
                self._queued.append((label, fn))
                return
            if pid == 0:  # the child: run the job, send its exception if any, leave without unwinding the parent
                code = 1
                try:
                    os.close(read)
                    _as_child(held)
                    try:
                        fn()
                        code = 0
                    except BaseException as exc:  # noqa: BLE001 - every failure goes to the parent, Ctrl-C too
                        _write_all(write, _failure(label, exc))
                finally:
                    os._exit(code)
            os.close(write)
            self._running[read] = (pid, label)

    def _reap_one(self) -> None:
        """Wait for one child to end; keep its error."""
        import select

        ready, _, _ = select.select(list(self._running), [], [])
        read = ready[0]
        pid, label = self._running.pop(read)
        chunks = []
        try:
            while chunk := os.read(read, 65536):
                chunks.append(chunk)
        finally:
            os.close(read)
        _, status = os.waitpid(pid, 0)
        if chunks:
            self._errors.append(_rebuilt(label, pickle.loads(b"".join(chunks))))
        elif status != 0:
            how = f"signal {os.WTERMSIG(status)}" if os.WIFSIGNALED(status) else f"exit code {os.WEXITSTATUS(status)}"
            self._errors.append(RuntimeError(f"{label}: the process drawing it ended with {how}"))

    def wait(self) -> None:
        """Wait for every job (run the queued ones, without fork); then raise
        the first job's exception, if one failed. Interrupted meanwhile, the
        running children are stopped (:meth:`terminate`)."""
        try:
            while self._running:
                self._reap_one()
        except BaseException:
            self.terminate()
            raise
        queued, self._queued = self._queued, []
        for _label, fn in queued:
            fn()
        if self._errors:
            first, self._errors = self._errors[0], []
            raise first

    def terminate(self) -> None:
        """Stop every running child (SIGTERM: its job sees a
        ``KeyboardInterrupt``) and reap it; queued jobs are dropped."""
        self._queued = []
        for pid, _label in self._running.values():
            try:
                os.kill(pid, signal.SIGTERM)
            except ProcessLookupError:
                pass
        for read, (pid, _label) in list(self._running.items()):
            os.close(read)
            while True:
                try:
                    os.waitpid(pid, 0)
                    break
                except InterruptedError:
                    continue
                except ChildProcessError:
                    break
        self._running = {}
        self._errors = []


class Kept:
    """In the arguments of :meth:`ForkedHelper.submit`: the value kept under
    ``name`` (:meth:`ForkedHelper.keep`), not sent again."""

    def __init__(self, name: str):
        self.name = name


class ForkedHelper:
    """A child forked now that runs ``prepare()`` (imports, say) while the
    parent goes on, then the jobs the parent submits, each in a child of its
    own, at most ``workers`` at a time (:class:`ForkedJobs`: a job's
    exception is raised in the parent when it waits, after the others have
    finished). A context manager: on an exception in the parent it stops the
    helper and the jobs.

    A job is ``fn(*args)``: ``fn`` and ``args`` are pickled to the helper
    (``fn`` a module-level function; an argument :class:`Kept` is the value
    :meth:`keep` sent once). Where :class:`ForkedJobs` would not fork
    (:func:`can_fork`, one worker), nothing is forked: the jobs run in the
    parent when it waits, ``prepare`` first.

    Parameters
    ----------
    prepare : callable
        Run once in the helper before any job (or in the parent, before the
        first job, where nothing is forked).
    workers : int, optional
        Jobs at a time (default: the CPUs this process may use).
    """

    def __init__(self, prepare, workers: int | None = None):
        self.workers = max(1, int(usable_cpus() if workers is None else workers))
        self._prepare = prepare
        self._kept = {}
        self._queued = []
        self.forked = self.workers > 1 and can_fork()
        self._pid = None
        if self.forked:
            self._start()

    def _start(self) -> None:
        down, up = os.pipe(), os.pipe()  # parent -> helper, helper -> parent
        with contextlib.suppress(ImportError, AttributeError, OSError):  # a large value in fewer, larger writes
            import fcntl

            fcntl.fcntl(down[1], fcntl.F_SETPIPE_SZ, 1 << 20)
        sys.stdout.flush()
        sys.stderr.flush()
        with _signals_held() as held:  # a Ctrl-C, a SIGTERM comes after the helper is known, not before
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", DeprecationWarning)
                    pid = os.fork()
            except OSError:  # no process to be had: the jobs run here
                for fd in (*down, *up):
                    os.close(fd)
                self.forked = False
                return
            if pid == 0:
                code = 1
                try:
                    os.close(down[1])
                    os.close(up[0])
                    _as_child(held)
                    self._serve(down[0], up[1])
                    code = 0
                except BaseException:  # noqa: BLE001 - stopped (the parent gone or interrupted): leave quietly
                    code = 1
                finally:
                    os._exit(code)
            os.close(down[0])
            os.close(up[1])
            self._pid, self._to, self._from = pid, down[1], up[0]

    def _serve(self, inbox: int, outbox: int) -> None:
        """The helper's loop: keep values and run jobs until the parent closes
        its end. ``prepare`` runs in a thread meanwhile, so that a large value
        sent early is read at once, not after it (the parent would wait on a
        full pipe); the first job starts, forked, once it is done."""
        import threading

        failed = []

        def prepare():
            try:
                self._prepare()
            except Exception as exc:  # noqa: BLE001 - reported at the first wait, as a job's failure
                failed.append(exc)

        ready = threading.Thread(target=prepare, name="ForkedHelper.prepare", daemon=True)
        ready.start()
        kept = {}
        with ForkedJobs(self.workers) as jobs:
            while True:
                try:
                    msg = _receive(inbox)
                except EOFError:
                    return
                if msg[0] == "keep":
                    kept[msg[1]] = msg[2]
                    continue
                ready.join()  # no fork while the thread may hold an import lock
                if msg[0] == "run" and not failed:
                    label, fn, args = msg[1:]
                    args = [kept[a.name] if isinstance(a, Kept) else a for a in args]
                    jobs.submit(label, lambda fn=fn, args=args: fn(*args))
                elif msg[0] == "wait":
                    try:
                        if failed:
                            raise failed[0]
                        jobs.wait()
                        _send(outbox, None)
                    except BaseException as exc:  # noqa: BLE001 - the first job's failure, to the parent
                        _send(outbox, _failure("a job", exc))

    def __enter__(self):
        return self

    def __exit__(self, kind, exc, tb):
        if kind is not None:
            self.terminate()
        else:
            self.close()
        return False

    def keep(self, name: str, value) -> None:
        """Send ``value`` once, for the jobs whose arguments hold ``Kept(name)``."""
        if self.forked:
            _send(self._to, ("keep", name, value))
        else:
            self._kept[name] = value

    def submit(self, label: str, fn, *args) -> None:
        """Run ``fn(*args)`` in a child of the helper (``label`` names it in an error)."""
        if self.forked:
            _send(self._to, ("run", label, fn, args))
        else:
            self._queued.append((fn, args))

    def wait(self) -> None:
        """Wait for every job submitted so far; then raise the first job's
        exception, if one failed (an ended helper: a ``RuntimeError``)."""
        if not self.forked:
            queued, self._queued = self._queued, []
            if queued and self._prepare is not None:
                self._prepare()
                self._prepare = None
            for fn, args in queued:
                fn(*[self._kept[a.name] if isinstance(a, Kept) else a for a in args])
            return
        try:
            _send(self._to, ("wait",))
            sent = _receive(self._from)
        except (EOFError, BrokenPipeError):
            raise RuntimeError(f"the helper process ended before its jobs were done ({self._end()})") from None
        except BaseException:
            self.terminate()
            raise
        if sent is not None:
            raise _rebuilt("a job", pickle.loads(sent))

    def _end(self) -> str:
        """Reap the helper; how it ended."""
        if self._pid is None:
            return "already reaped"
        _, status = os.waitpid(self._pid, 0)
        self._pid = None
        if os.WIFSIGNALED(status):
            return f"signal {os.WTERMSIG(status)}"
        return f"exit code {os.WEXITSTATUS(status)}"

    def close(self) -> None:
        """End the helper once its jobs are done (the parent's end closed: it leaves)."""
        self._queued = []
        if not self.forked or self._pid is None:
            return
        for fd in (self._to, self._from):
            with contextlib.suppress(OSError):
                os.close(fd)
        self._end()

    def terminate(self) -> None:
        """Stop the helper and its running jobs (SIGTERM: a job sees a
        ``KeyboardInterrupt``) and reap it; nothing more runs."""
        self._queued = []
        if not self.forked or self._pid is None:
            return
        with contextlib.suppress(ProcessLookupError):
            os.kill(self._pid, signal.SIGTERM)
        for fd in (self._to, self._from):
            with contextlib.suppress(OSError):
                os.close(fd)
        while True:
            try:
                self._end()
                break
            except InterruptedError:
                continue
            except ChildProcessError:
                self._pid = None
                break
