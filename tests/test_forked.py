"""ridecomfort_analysis.forked: jobs in forked children give what they would give
in the parent (files written, the first failure raised with its own type
and message after the others have finished), and without fork the same
jobs run in the parent, in order, when it waits. The same of a
ForkedHelper's jobs, run in children of a helper forked early and made
ready first; its failure to get ready, or its end, is an error when the
parent waits."""

import os
import time

import pytest

from ridecomfort_analysis.forked import ForkedJobs, can_fork

forking = pytest.mark.skipif(not can_fork(), reason="no fork here: the jobs run in the parent (tested below)")


def _write(path, text):
    def job():
        path.write_text(text)

    return job


@forking
def test_children_write_and_the_first_failure_is_raised_after_the_others(tmp_path):
    def full_disk():
        raise OSError(28, "No space left on device")

    def slow():
        time.sleep(0.3)
        (tmp_path / "slow.txt").write_text(str(os.getpid()))

    with ForkedJobs(workers=2) as jobs:
        assert jobs.forked
        jobs.submit("a", _write(tmp_path / "a.txt", "a"))
        jobs.submit("disk", full_disk)
        jobs.submit("slow", slow)  # a third job waits for a free worker
        with pytest.raises(OSError, match="No space left on device") as err:
            jobs.wait()
    assert err.value.errno == 28
    assert (tmp_path / "a.txt").read_text() == "a"
    assert int((tmp_path / "slow.txt").read_text()) != os.getpid()  # drawn in a child, finished before the raise


@forking
def test_a_child_that_dies_without_a_word_is_an_error_naming_its_job(tmp_path):
    with ForkedJobs(workers=2) as jobs:
        jobs.submit("figure.png", lambda: os._exit(3))
        with pytest.raises(RuntimeError, match=r"figure\.png: the process drawing it ended with exit code 3"):
            jobs.wait()


@forking
def test_an_interrupted_parent_stops_its_children(tmp_path):
    started = tmp_path / "started"

    def sleeper():
        started.write_text("")
        try:
            time.sleep(30)
        except KeyboardInterrupt:  # SIGTERM from terminate() arrives as Ctrl-C does
            (tmp_path / "stopped").write_text("")
            raise

    t0 = time.perf_counter()
    with pytest.raises(KeyboardInterrupt), ForkedJobs(workers=2) as jobs:
        jobs.submit("sleeper", sleeper)
        while not started.exists():
            time.sleep(0.01)
        raise KeyboardInterrupt
    assert time.perf_counter() - t0 < 10 and (tmp_path / "stopped").exists()


def test_without_fork_the_jobs_run_in_the_parent_in_order_when_it_waits(tmp_path):
    order = []
    with ForkedJobs(workers=1) as jobs:
        assert not jobs.forked
        jobs.submit("one", lambda: order.append(1))
        jobs.submit("two", lambda: order.append(2))
        assert order == []
        jobs.wait()
    assert order == [1, 2]


@forking
def test_where_no_child_can_be_made_the_job_runs_in_the_parent(tmp_path, monkeypatch):
    def no_fork():
        raise BlockingIOError(11, "Resource temporarily unavailable")

    monkeypatch.setattr(os, "fork", no_fork)
    with ForkedJobs(workers=2) as jobs:
        jobs.submit("a", lambda: (tmp_path / "a.txt").write_text(str(os.getpid())))
        assert not (tmp_path / "a.txt").exists()
        jobs.wait()
    assert int((tmp_path / "a.txt").read_text()) == os.getpid()


class _Odd(Exception):
    def __init__(self, a, b):  # rebuilt from its args (one string) on unpickling, this fails
        super().__init__(f"{a} and {b}")


@forking
def test_an_exception_that_cannot_be_rebuilt_keeps_its_text(tmp_path, monkeypatch):
    import copyreg

    def odd():
        raise _Odd("this", "that")

    # pickled the default way (by its args): dask.distributed, imported by other tests in this process,
    # installs tblib's pickling of every exception class there is, which rebuilds one from its state
    monkeypatch.delitem(copyreg.dispatch_table, _Odd, raising=False)
    with ForkedJobs(workers=2) as jobs:
        jobs.submit("odd.png", odd)
        with pytest.raises(RuntimeError, match=r"odd\.png: _Odd: this and that"):
            jobs.wait()


# --- ForkedHelper: forked early, made ready, then the parent's jobs, each in a child of its own ---------------------


def _write_pid(path, text):
    """A job for ForkedHelper (module level: it is pickled to the helper)."""
    path.write_text(f"{text} {os.getpid()}")


def _fail_with_full_disk(_path):
    raise OSError(28, "No space left on device")


def _mark_ready(path):
    path.write_text(str(os.getpid()))


def _wait_then_write(started, path):
    try:  # the mark inside: a stop that comes while it is written is handled too
        started.write_text("")
        time.sleep(30)
    except KeyboardInterrupt:
        path.write_text("stopped")
        raise


@forking
def test_the_helper_gets_ready_then_runs_each_job_in_a_child_with_what_was_kept(tmp_path):
    import functools

    from ridecomfort_analysis.forked import ForkedHelper, Kept

    ready = tmp_path / "ready"
    with ForkedHelper(functools.partial(_mark_ready, ready), workers=2) as helper:
        assert helper.forked
        helper.keep("text", "kept once")
        helper.submit("a", _write_pid, tmp_path / "a.txt", Kept("text"))
        helper.submit("b", _write_pid, tmp_path / "b.txt", "sent")
        helper.wait()
        text_a, pid_a = (tmp_path / "a.txt").read_text().rsplit(" ", 1)
        text_b, pid_b = (tmp_path / "b.txt").read_text().rsplit(" ", 1)
    assert (text_a, text_b) == ("kept once", "sent")
    helper_pid = int(ready.read_text())
    # neither in this process nor in the helper itself: each job in a child of the helper
    assert len({os.getpid(), helper_pid, int(pid_a), int(pid_b)}) == 4


@forking
def test_the_helpers_first_failure_is_raised_when_the_parent_waits(tmp_path):
    from ridecomfort_analysis.forked import ForkedHelper

    with ForkedHelper(lambda: None, workers=2) as helper:
        helper.submit("disk", _fail_with_full_disk, tmp_path)
        helper.submit("a", _write_pid, tmp_path / "a.txt", "a")
        with pytest.raises(OSError, match="No space left on device") as err:
            helper.wait()
    assert err.value.errno == 28 and (tmp_path / "a.txt").exists()


@forking
def test_a_helper_that_cannot_get_ready_fails_its_wait_with_the_reason(tmp_path):
    from ridecomfort_analysis.forked import ForkedHelper

    def no_matplotlib():
        raise ImportError("No module named 'matplotlib'")

    with ForkedHelper(no_matplotlib, workers=2) as helper:
        helper.submit("a", _write_pid, tmp_path / "a.txt", "a")
        with pytest.raises(ImportError, match="No module named 'matplotlib'"):
            helper.wait()
    assert not (tmp_path / "a.txt").exists()


@forking
def test_an_interrupted_parent_stops_the_helper_and_its_jobs(tmp_path):
    from ridecomfort_analysis.forked import ForkedHelper

    started = tmp_path / "started"
    t0 = time.perf_counter()
    with pytest.raises(KeyboardInterrupt), ForkedHelper(lambda: None, workers=2) as helper:
        helper.submit("sleeper", _wait_then_write, started, tmp_path / "stopped")
        while not started.exists():
            time.sleep(0.01)
        raise KeyboardInterrupt
    assert time.perf_counter() - t0 < 10 and (tmp_path / "stopped").read_text() == "stopped"


def test_without_fork_the_helpers_jobs_run_here_when_it_waits_after_getting_ready(tmp_path):
    from ridecomfort_analysis.forked import ForkedHelper, Kept

    order = []
    with ForkedHelper(lambda: order.append("ready"), workers=1) as helper:
        assert not helper.forked
        helper.keep("n", 2)
        helper.submit("one", order.append, 1)
        helper.submit("two", order.append, Kept("n"))
        assert order == []
        helper.wait()
    assert order == ["ready", 1, 2]


@forking
def test_a_helper_that_dies_is_an_error_saying_how_it_ended(tmp_path):
    from ridecomfort_analysis.forked import ForkedHelper

    with ForkedHelper(lambda: os._exit(3), workers=2) as helper:
        helper.submit("a", _write_pid, tmp_path / "a.txt", "a")
        with pytest.raises(RuntimeError, match=r"the helper process ended before its jobs were done \(exit code 3\)"):
            helper.wait()
