"""One FMI 2.0 co-simulation instance driven through FMPy: the one host
wrapper of the project (the master, the compliance suite, the tests and the
benchmarks all use it).

* the model description and its variables by name (:func:`read_variables`);
* the FMU unpacked into a temporary folder of its own (or one the caller
  gives and keeps), removed with the instance;
* every message the FMU logs, kept in :attr:`FmuInstance.log` as
  ``(status, category, message)`` and routed to this instance even with
  several FMUs in one process (:mod:`orchestrator.engine.fmilog`), optionally
  echoed to ``stderr``;
* values set and read by name: :meth:`FmuInstance.set` / :meth:`get` pass
  FMPy's exceptions through (the compliance checks read their status);
  :meth:`set_value` and :meth:`call` re-raise any failure as a
  :class:`CosimError` naming the instance, the call and the time (the
  master);
* ``terminate`` (when initialised) and ``freeInstance`` on :meth:`close` or
  on leaving the ``with`` block, on every exit path; as FMI 2.0 allows,
  ``terminate`` is skipped after a call returned ``fmi2Error`` (only
  ``freeInstance`` or ``reset`` may follow) and nothing is called after
  ``fmi2Fatal``;
* only FMI 2.0: an FMU of another FMI version is refused by name
  (:func:`read_variables`).
"""

from __future__ import annotations

import contextlib
import functools
import shutil
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from orchestrator.engine.files import file_stamp, forget_unpacked_fmu

__all__ = [
    "STATUS_LABELS",
    "CosimError",
    "FmuInstance",
    "Variable",
    "binary_problem",
    "python_code_problem",
    "read_variables",
    "reading_warnings",
    "status_label",
]

#: FMI 2.0 status codes 0..5 by name
STATUS_LABELS = ("OK", "WARNING", "DISCARD", "ERROR", "FATAL", "PENDING")


class CosimError(RuntimeError):
    """An FMI call failed; carries the instance, the call, the simulation
    time, the instance's log (``(label, message)``) and the FMI status when
    the failure came with one."""

    def __init__(self, message, instance=None, call=None, time=None, log=None, status=None):
        super().__init__(message)
        self.instance = instance
        self.call = call
        self.time = time
        self.log = log or []
        self.status = status


@dataclass
class Variable:
    name: str
    vr: int
    type: str
    causality: str
    variability: str
    unit: str | None
    start: object = None

    @property
    def constant(self) -> bool:
        """A constant (``variability="constant"``): never set; a standalone
        FMU declares so what was fixed at export."""
        return self.variability == "constant"

    def is_start(self, value) -> bool:
        """Whether ``value`` (a scenario's Python value) is this variable's
        start value, compared as its FMI type."""
        start = self.start
        try:
            if self.type == "Real":
                return float(value) == float(start)
            if self.type in ("Integer", "Enumeration"):
                return int(value) == int(start)
            if self.type == "Boolean":

                def truth(x):
                    return x.strip().lower() in ("true", "1") if isinstance(x, str) else bool(x)

                return truth(value) == truth(start)
            return str(value) == str(start)
        except (TypeError, ValueError):
            return False


def constant_problem(where: str, var: Variable, value) -> str:
    """The message for a value given to a constant (``where``: the key, e.g.
    ``fmus.occupant.parameters.backrest_angle``) other than its own."""
    return (
        f"{where} = {value!r}: {var.name} is fixed at {var.start} in this FMU (a constant: a standalone FMU's value "
        "fixed at export); export the FMU for the value you need: python -m orchestrator run SCENARIO --standalone "
        "exports the built-in FMUs for the scenario's values, python build_fmus.py --standalone NAME --set "
        "NAME.PARAMETER=VALUE for one value"
    )


def read_variables(path):
    """``(model_description, {name: Variable})`` of an FMU (a file or an
    unpacked folder); a Real's unit is its own or its declared type's. A
    model description that FMPy's strict reading refuses is read leniently,
    the problems kept for :func:`reading_warnings`.

    Read once per file version in a process (a run reads each FMU's model
    description to validate, to link and to host it): cached by the path of
    the archive or of the folder's ``modelDescription.xml`` with its inode,
    size and change times. The dictionary is a fresh copy per call."""
    p = Path(path)
    f = p / "modelDescription.xml" if p.is_dir() else p
    stamp = file_stamp(f)
    if stamp is None:
        return _read_variables(str(path))
    md, variables = _read_variables_cached(str(f.resolve()), str(path), stamp)
    return md, dict(variables)


@functools.lru_cache(maxsize=32)
def _read_variables_cached(_file: str, path: str, _stamp: tuple):
    return _read_variables(path)


def _read_variables(path: str):
    from fmpy import read_model_description
    from fmpy.model_description import ValidationError

    try:
        md = read_model_description(str(path))
        problems = []
    except ValidationError as exc:
        # FMPy's strict reading (the FMI 2.0 schema and its own checks) refuses model descriptions that other
        # masters run (a Simulink FMU's extra attributes); read it leniently and keep the problems as warnings
        problems = [str(p) for p in getattr(exc, "problems", None) or [exc]]
        try:
            md = read_model_description(str(path), validate=False)
        except Exception as again:  # noqa: BLE001 - unreadable even so: refused, naming why
            raise CosimError(
                f"{path}: its modelDescription.xml cannot be read ({again}; strictly: {'; '.join(problems)}); "
                "export the FMU again with a valid model description"
            ) from None
    if problems:  # (FMPy's ModelDescription takes no new attribute; held with it, so its id stays its own)
        _READING_PROBLEMS[id(md)] = (md, problems)
    if md.fmiVersion != "2.0":
        raise CosimError(
            f"{path} is an FMI {md.fmiVersion} FMU; this host runs FMI 2.0 co-simulation FMUs only "
            '(fmiVersion="2.0" in modelDescription.xml)'
        )
    variables = {}
    for v in md.modelVariables:
        unit = None
        if v.type == "Real":
            unit = v.unit or (v.declaredType.unit if v.declaredType is not None else None)
        variables[v.name] = Variable(v.name, v.valueReference, v.type, v.causality, v.variability, unit, v.start)
    return md, variables


def reading_warnings(md) -> list:
    """What the strict reading of a model description found and the lenient
    reading let pass (:func:`read_variables`), one message each."""
    return [
        f"modelDescription.xml does not pass FMPy's strict reading (read leniently, as libcosim and Ecos do): {p}"
        for p in _READING_PROBLEMS.get(id(md), (None, []))[1]
    ]


#: id(model description) -> (it, the problems its strict reading found), for the few that have any
_READING_PROBLEMS: dict = {}


def binary_problem(path, md, label=None) -> str | None:
    """Why the co-simulation FMU at ``path`` (an archive or an unpacked
    folder; ``md`` its model description) cannot run on this platform: no
    ``binaries/<platform>/<modelIdentifier><extension>`` for FMPy's platform
    (``linux64``, ``win64``, ``darwin64``...), naming the platforms it has
    (and the FMU as ``label``, default its file name); ``None`` when it has one."""
    import zipfile

    from fmpy import platform, sharedLibraryExtension

    if md.coSimulation is None:
        return None
    want = f"binaries/{platform}/{md.coSimulation.modelIdentifier}{sharedLibraryExtension}"
    p = Path(path)
    try:
        if p.is_dir():
            if (p / want).is_file():  # the common case, without listing the folder
                return None
            names = {str(f.relative_to(p).as_posix()) for f in (p / "binaries").rglob("*") if f.is_file()}
        else:
            names = _archive_names(str(p), file_stamp(p))
    except (OSError, zipfile.BadZipFile):
        return None  # unreadable: reported where it is read
    if want in names:
        return None
    have = sorted({n.split("/")[1] for n in names if n.startswith("binaries/") and n.count("/") >= 2})
    sources = any(n.startswith("sources/") for n in names)
    return (
        f"{label or p.name} has no binary for this platform ({want} is missing; it has "
        + (f"binaries for {', '.join(have)}" if have else "no binaries")
        + (", and sources/ that this host does not compile" if sources else "")
        + f"): use an FMU exported for {platform}"
    )


@functools.lru_cache(maxsize=64)
def _archive_names(path: str, _stamp) -> frozenset:
    """The member names of the archive at ``path``, once per version of the
    file (:func:`file_stamp`) in a process: a sweep checks every case's FMUs."""
    import zipfile

    with zipfile.ZipFile(path) as z:
        return frozenset(z.namelist())


def python_code_problem(path, label=None) -> str | None:
    """The first Python file of a pythonfmu FMU (``resources/slavemodule.txt``
    names its module) that does not compile, naming the FMU (``label``,
    default its file name), the file, the line and Python's message; ``None``
    for an FMU whose Python compiles or that carries none. Such an FMU fails
    when it is instantiated, at t = 0 (its loader then says the same). Every
    ``.py`` under ``resources/`` is compiled, none run. Once per file version
    in a process (cached like :func:`read_variables`); ``path`` is an archive
    or an unpacked folder."""
    p = Path(path)
    f = p / "modelDescription.xml" if p.is_dir() else p
    try:
        st = f.stat()
    except OSError:
        return None  # unreadable: reported where it is read
    stamp = (st.st_ino, st.st_size, st.st_mtime_ns, st.st_ctime_ns)
    problem = _python_code_problem(str(f.resolve()), str(path), stamp)
    return None if problem is None else f"{label or p.name}: {problem}"


@functools.lru_cache(maxsize=32)
def _python_code_problem(_file: str, path: str, _stamp: tuple) -> str | None:
    import zipfile

    from orchestrator.engine.files import ZIP_READ_ERRORS

    p = Path(path)
    try:
        if p.is_dir():
            res = p / "resources"
            if not (res / "slavemodule.txt").is_file():
                return None
            sources = [
                (f"resources/{q.relative_to(res).as_posix()}", q.read_bytes()) for q in sorted(res.rglob("*.py"))
            ]
        else:
            with zipfile.ZipFile(p) as z:
                names = sorted(n for n in z.namelist() if n.startswith("resources/"))
                if "resources/slavemodule.txt" not in names:
                    return None
                sources = [(n, z.read(n)) for n in names if n.endswith(".py")]
    except ZIP_READ_ERRORS:
        return None  # unreadable: reported where it is read
    for name, source in sources:
        try:
            compile(source, name, "exec", dont_inherit=True)
        except SyntaxError as exc:  # IndentationError and TabError too
            where = f", line {exc.lineno}" if exc.lineno else ""
            return (
                f"its Python code does not compile: {type(exc).__name__} in {name}{where}: {exc.msg}; the FMU "
                "would fail when instantiated: correct that code (the FMU's sources) and build the FMU again"
            )
        except ValueError as exc:  # a NUL byte, an undecodable source
            return f"its Python code does not compile: {name}: {exc}; correct it and build the FMU again"
    return None


#: the binding of each FMI function FMPy's ``_loadFunctions`` computes (``[(name, argnames, argtypes,
#: restype)]``, by class): the same for every library, so computed once per process
_BINDINGS: dict = {}


@functools.cache
def _slave_class():
    """``fmpy.fmi2.FMU2Slave`` binding its FMI functions from :data:`_BINDINGS`:
    FMPy derives each function's C types from its Python signature for every
    instance (``inspect.signature`` of 40 methods, about 10 ms: a sweep's case
    of three FMUs paid 30 ms); the binding is a fact of FMPy's class, not of
    the library, so it is derived once (by FMPy's own code) and replayed."""
    from fmpy.fmi2 import FMU2Slave

    class Slave(FMU2Slave):
        def _loadFunctions(self) -> None:  # FMPy picks the functions by the class's name: FMU2...
            table = _BINDINGS.get(FMU2Slave)
            if table is None:
                super()._loadFunctions()
                _BINDINGS[FMU2Slave] = [(n, f.argnames, f.argtypes, f.restype) for n, f in self._functions.items()]
                return
            for name, argnames, argtypes, restype in table:
                c_fun = getattr(self.dll, name)
                c_fun.argnames, c_fun.argtypes, c_fun.restype = argnames, argtypes, restype
                self._functions[name] = c_fun

    Slave.__name__ = Slave.__qualname__ = "FMU2Slave"
    return Slave


def status_label(status) -> str:
    """``"OK"`` ... ``"PENDING"`` for an FMI status code."""
    return STATUS_LABELS[status] if isinstance(status, int) and 0 <= status < len(STATUS_LABELS) else str(status)


class FmuInstance:
    """One co-simulation instance of the FMU at ``path``.

    ``unzipdir``: an unpacked copy to use (kept); by default the FMU is
    unpacked into a temporary folder that :meth:`close` removes.
    ``echo``: print messages with a status above OK to ``stderr`` (``"all"``:
    every message). ``instantiate=False`` leaves :meth:`instantiate` to the
    caller (the master reads every model description first)."""

    def __init__(
        self, path, name: str = "instance", unzipdir=None, logging_on: bool = True, echo=False, instantiate=True
    ):
        from fmpy import extract

        self.path = Path(path)
        self.name = name
        if unzipdir is None and not self.path.is_file():
            raise FileNotFoundError(f"FMU {self.path} for instance {name!r} does not exist")
        self.md, self.variables = read_variables(unzipdir or self.path)
        if self.md.coSimulation is None:
            raise CosimError(f"{self.path} is not a co-simulation FMU", instance=name)
        self.echo = echo
        self.log = []
        self._own_dir = unzipdir is None
        if self._own_dir:
            tmp = tempfile.mkdtemp(prefix=f"ridecomfort-{name}-")
            try:
                self.unzipdir = extract(str(self.path), unzipdir=tmp)
            except BaseException:  # an interrupt (Ctrl-C, SIGTERM) while unpacking: nothing left behind
                shutil.rmtree(tmp, ignore_errors=True)
                raise
        else:
            self.unzipdir = str(unzipdir)
        self.slave = None
        self._log_token = None
        self._callbacks = None
        self._path_before = None  # sys.path when instantiated (close: did the FMU add to it?)
        self.initialized = False
        self.failed_status = 0  # the worst FMI status a call returned: 3 error, 4 fatal (see close)
        self.first_error_ns = None  # time.perf_counter_ns() of the first message logged as error or worse
        if instantiate:
            try:
                self.instantiate(logging_on)
            except BaseException:
                self.close()  # nothing left behind: the unpacked folder, the log route
                raise

    # -- lifecycle --------------------------------------------------------------------------------

    def instantiate(self, logging_on: bool = True):
        from orchestrator.engine import fmilog

        log, echo, name = self.log, self.echo, self.name

        def handler(status, category, message):
            log.append((status, category, message))
            if status >= 3 and self.first_error_ns is None:  # which of several instances failed first
                self.first_error_ns = time.perf_counter_ns()
            if echo and (status > 0 or echo == "all"):
                print(f"[{name}] {status_label(status)}: {message}", file=sys.stderr)

        # routed by instance: FMPy's logger proxy alone would send every FMU's messages to the last one
        self._callbacks, self._log_token = fmilog.make_callbacks(handler, self.name)
        self._path_before = frozenset(p for p in sys.path if isinstance(p, str))  # what close compares with
        self.slave = _slave_class()(
            guid=self.md.guid,
            unzipDirectory=self.unzipdir,
            modelIdentifier=self.md.coSimulation.modelIdentifier,
            instanceName=self.name,
        )
        self.call("instantiate", self.slave.instantiate, callbacks=self._callbacks, loggingOn=logging_on)

    def initialize(self, start_time: float = 0.0, **parameters):
        """Set up the experiment, set ``parameters`` by name, enter and leave
        initialisation (FMI 2.0's sequence: an FMU may reset its variables in
        ``fmi2SetupExperiment``)."""
        self.slave.setupExperiment(startTime=start_time)
        if parameters:
            self.set(**parameters)
        self.slave.enterInitializationMode()
        self.initialized = True
        self.slave.exitInitializationMode()

    def close(self):
        """Terminate (if initialised) and free; never raises. After a call
        returned ``fmi2Error`` only ``fmi2FreeInstance`` is called (FMI 2.0
        allows no ``fmi2Terminate`` then); after ``fmi2Fatal`` nothing is
        (the instance and its library are left as they are)."""
        s = self.slave
        if s is not None and self.failed_status < 4:
            if self.initialized and self.failed_status < 3:
                with contextlib.suppress(Exception):
                    s.terminate()
            with contextlib.suppress(Exception):
                s.freeInstance()
            # FMPy's freeInstance already unloads the shared library; a second
            # freeLibrary (a double dlclose) was seen to corrupt the heap at exit.
        if self._log_token is not None:
            from orchestrator.engine import fmilog

            fmilog.release(self._log_token)
            self._log_token = None
        self.slave = None
        self.initialized = False
        before = self._path_before
        if before is None or any(p not in before for p in sys.path if isinstance(p, str)):
            forget_unpacked_fmu(self.unzipdir)  # an FMU that put its folder on sys.path (pythonfmu)
        if self._own_dir:
            shutil.rmtree(self.unzipdir, ignore_errors=True)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # -- calls ------------------------------------------------------------------------------------

    def call(self, what, fn, *args, time=None, **kw):
        """``fn(*args, **kw)``; any failure re-raised as :class:`CosimError`
        with the instance, the call, the time and the FMU's last complaint."""
        try:
            return fn(*args, **kw)
        except Exception as exc:  # noqa: BLE001 - every FMI failure is re-raised with instance and time
            raise self.failure(what, "failed", time, f": {exc}", getattr(exc, "status", None)) from None

    def failure(self, what, outcome, time=None, reason="", status=None) -> CosimError:
        """The :class:`CosimError` of a failed call: ``instance 'name' (file):
        <what> <outcome> at t = ... s<reason>; FMU said: <its last complaint>``
        (the FMU's file named first: a scenario may use one FMU twice, or one
        of its own beside a built-in one of the same kind)."""
        if isinstance(status, int) and status >= 3:
            self.failed_status = max(self.failed_status, status)
        complaints = [m for (s, _, m) in self.log if s > 0]
        detail = f"; FMU said: {complaints[-1]}" if complaints else ""
        when = f" at t = {time:.6g} s" if time is not None else ""
        return CosimError(
            f"instance {self.name!r} ({self.path.name}): {what} {outcome}{when}{reason}{detail}",
            instance=self.name,
            call=what,
            time=time,
            log=self.labelled_log(),
            status=status,
        )

    def var(self, name: str) -> Variable:
        try:
            return self.variables[name]
        except KeyError:
            raise CosimError(
                f"instance {self.name!r} ({self.path.name}) has no variable {name!r}", instance=self.name
            ) from None

    def _setter(self, v: Variable, value):
        """``(FMPy setter, converted value)`` for one variable."""
        s = self.slave
        if v.type == "Real":
            return s.setReal, float(value)
        if v.type in ("Integer", "Enumeration"):
            return s.setInteger, int(value)
        if v.type == "Boolean":
            return s.setBoolean, bool(value)
        if v.type == "String":
            return s.setString, str(value)
        raise CosimError(f"variable {v.name!r} of type {v.type} cannot be set", instance=self.name)  # pragma: no cover

    def set(self, **values):
        """Set variables by name; FMPy's exception (with its ``status``) on a refusal."""
        for name, value in values.items():
            v = self.var(name)
            fn, x = self._setter(v, value)
            fn([v.vr], [x])

    def set_value(self, name, value, time=None):
        """Set one variable by name; a refusal is a :class:`CosimError`."""
        v = self.var(name)
        fn, x = self._setter(v, value)
        self.call(f"set{v.type}({name})", fn, [v.vr], [x], time=time)

    def get(self, *names):
        out = []
        s = self.slave
        for name in names:
            v = self.var(name)
            if v.type == "Real":
                out.append(s.getReal([v.vr])[0])
            elif v.type in ("Integer", "Enumeration"):
                out.append(s.getInteger([v.vr])[0])
            elif v.type == "Boolean":
                out.append(s.getBoolean([v.vr])[0])
            else:
                value = s.getString([v.vr])[0]
                out.append(value.decode() if isinstance(value, bytes) else value)
        return out

    def refs(self, names):
        return [self.var(n).vr for n in names]

    @property
    def real_inputs(self):
        return [v.name for v in self.variables.values() if v.causality == "input" and v.type == "Real"]

    @property
    def real_outputs(self):
        return [v.name for v in self.variables.values() if v.causality == "output" and v.type == "Real"]

    # -- messages ---------------------------------------------------------------------------------

    def errors(self):
        """Messages logged with status error or worse."""
        return [m for s, _, m in self.log if s >= 3]

    def labelled_log(self):
        """The log as ``(status label, message)``."""
        return [(status_label(s), m) for s, _, m in self.log]
