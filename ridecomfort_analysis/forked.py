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
"""

from __future__ import annotations

import os
import pickle
import signal
import sys
import warnings

__all__ = ["ForkedJobs", "can_fork", "usable_cpus"]


def can_fork() -> bool:
    """Whether :class:`ForkedJobs` runs jobs in child processes here (Linux
    with ``os.fork``; macOS's system libraries do not survive a fork)."""
    return hasattr(os, "fork") and sys.platform.startswith("linux")


def usable_cpus() -> int:
    """The CPUs this process may run on."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def _interrupt(signum, frame):
    raise KeyboardInterrupt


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

    def __enter__(self):
        return self

    def __exit__(self, kind, exc, tb):
        if kind is not None:
            self.terminate()
        return False

    def submit(self, label: str, fn) -> None:
        """Run ``fn()`` (its result is dropped: it writes what it makes) in a
        child, once fewer than ``workers`` run (where no child can be made,
        in the parent when it waits); ``label`` names it in an error."""
        if not self.forked:
            self._queued.append((label, fn))
            return
        while len(self._running) >= self.workers:
            self._reap_one()
        read, write = os.pipe()
        sys.stdout.flush()
        sys.stderr.flush()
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
                signal.signal(signal.SIGINT, signal.default_int_handler)
                signal.signal(signal.SIGTERM, _interrupt)
                try:
                    fn()
                    code = 0
                except BaseException as exc:  # noqa: BLE001 - every failure goes to the parent, Ctrl-C too
                    try:
                        pickled = pickle.dumps(exc)
                    except Exception:  # noqa: BLE001 - an exception that does not pickle: its text only
                        pickled = None
                    payload = pickle.dumps({"text": f"{type(exc).__name__}: {exc}", "exception": pickled})
                    view = memoryview(payload)
                    while view:
                        view = view[os.write(write, view) :]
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
            sent = pickle.loads(b"".join(chunks))
            try:
                self._errors.append(pickle.loads(sent["exception"]))
            except Exception:  # noqa: BLE001 - not pickled, or its class cannot be rebuilt here: its text
                self._errors.append(RuntimeError(f"{label}: {sent['text']}"))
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
