"""The co-simulation master: loads FMI 2.0 co-simulation FMUs through FMPy's
low-level :class:`fmpy.fmi2.FMU2Slave`, connects variables and steps them
with a fixed communication step (default) or an adaptive one with rollback,
in one pass or iterated per step.

One function owns the master algorithm: :meth:`Master.run`. Time is always
``t0 + k h``, never accumulated.

Coupling schemes
----------------
``jacobi``
    At every communication point ``t_k`` all inputs are set from the outputs
    at ``t_k``; then every FMU steps from ``t_k`` to ``t_k + h``.
``gauss-seidel`` (default)
    FMUs step one after the other in ``order``; an FMU's inputs are set just
    before it steps, from the outputs its sources have *now*: for a source
    that has already stepped in this macro step, that is its output at
    ``t_{k+1}``.

The seat interface is a loop (vehicle motion -> occupant force -> vehicle).
The ridecomfort FMUs read their inputs as the values at the *start* of the
step and extend them over the step with the derivative inputs (position,
velocity, acceleration). With that convention the Gauss-Seidel order
road -> vehicle -> occupant would hand the occupant the seat motion of
``t_{k+1}`` as if it were that of ``t_k`` (a lead of one step). So a link can
be declared ``start_of_step``: its destination always receives the source's
value at ``t_k`` (the value captured before any FMU of the macro step moved),
whatever the order. The standard couplings of :mod:`orchestrator.apps.scenario`
mark every road -> vehicle and vehicle <-> occupant link so; this makes the
seat-interface exchange time-consistent in both schemes, and the remaining
coupling error is the zero-order hold of the occupant's force inside the
vehicle's step (first order in ``h``; measured against the monolithic
reference in ``benchmarks/bench_cosim.py``).

Step control and iterative coupling (``step_control = "adaptive"``,
``coupling_iterations > 1``) are described in ``docs/orchestrator.md``
("Adaptive communication step", "Iterative coupling"); they run in
:meth:`Master._run_controlled`, the fixed single-pass loop in
:meth:`Master.run` is untouched by them.

Types: Real links and records go through ``fmi2GetReal``/``fmi2SetReal``
(:class:`_FastIO`); Integer, Enumeration, Boolean and String links and
records through each type's own calls (:class:`_TypedIO`): FMI 2.0 value
references are unique per type only. A String record's column holds text.
"""

from __future__ import annotations

import contextlib
import math
import sys
import time as _time
from ctypes import byref, c_void_p
from dataclasses import dataclass, field

import numpy as np

from orchestrator.engine.fmuhost import (
    CosimError,
    FmuInstance,
    Variable,
    binary_problem,
    constant_problem,
    read_variables,
    reading_warnings,
    status_label,
)
from orchestrator.engine.limits import run_size_problems

__all__ = ["SCHEMES", "CosimError", "FmuInstance", "Link", "Master", "Result", "Variable", "read_variables"]

SCHEMES = ("gauss-seidel", "jacobi")
STEP_CONTROLS = ("fixed", "adaptive")
#: FMI 2.0 status kinds (fmi2StatusKind)
_LAST_SUCCESSFUL_TIME, _TERMINATED = 2, 3
_WHOLE = 1e-9  # relative slack for "a whole number of steps" (the one tolerance: scenarios, archives, master)


def split_steps(start: float, stop: float, step: float) -> tuple:
    """``(n_steps, last_step)``: the communication steps from ``start`` to
    ``stop`` [s] of ``step`` [s], the last one shortened to land on ``stop``
    where ``(stop - start) / step`` is not a whole number (within a relative
    ``1e-9``): ``last_step`` its length [s], else ``None``."""
    span = (stop - start) / step
    whole = round(span)
    if abs(span - whole) <= _WHOLE * max(1.0, span):
        return int(whole), None
    n = int(math.floor(span)) + 1
    return n, stop - (start + (n - 1) * step)


def shortened_step_problem(name, file, start, stop, step) -> str:
    """Why an FMU that cannot vary its step (``canHandleVariableCommunicationStepSize``
    false) cannot run an experiment whose last step is shortened."""
    return (
        f"instance {name!r} ({file}) cannot take a shorter last step "
        "(canHandleVariableCommunicationStepSize is false) and (stop - start) / step = "
        f"{(stop - start) / step:.9g} is not a whole number of steps: choose a stop "
        f"time of start + a whole number of steps of {step:g} s"
    )


@dataclass(frozen=True)
class Link:
    """``src.out -> dst.in``; ``start_of_step`` as explained in the module."""

    src: str
    src_var: str
    dst: str
    dst_var: str
    start_of_step: bool = False
    iterate: bool = False  # part of the loop that iterative coupling repeats (the seat force)
    #: carries a time derivative of another link into the same FMU (the road's rate, the seat velocity and
    #: acceleration): the adaptive step's error estimate covers the channel through its value link
    rate: bool = False
    #: the destination reads this input as its value at the END of the step (``input_timing = "end"``): the
    #: master hands it the source's value at ``t + h``, live where the source has stepped already in this
    #: pass, else the iterate of its end value (first pass: extrapolated); needs ``coupling_iterations > 1``
    end_of_step: bool = False

    def __str__(self):
        return f"{self.src}.{self.src_var} -> {self.dst}.{self.dst_var}"


@dataclass
class Result:
    time: np.ndarray
    columns: dict  # "instance.variable" -> ndarray
    units: dict  # "instance.variable" -> unit string or ""
    complete: bool
    steps: int
    wall_time: float
    error: str | None = None
    fmu_info: dict = field(default_factory=dict)
    messages: dict = field(default_factory=dict)
    interrupted: bool = False  # stopped by Ctrl-C (SIGINT) after the last completed step
    rejected_steps: int = 0  # adaptive steps rejected and repeated from the saved state
    replayed_steps: int = 0  # accepted steps taken again after a rejection, from the last checkpoint
    min_step: float | None = None  # the smallest and largest communication step taken [s]
    max_step: float | None = None
    iterations_mean: float = 1.0  # coupling passes per accepted step
    iterations_max: int = 1
    events: list = field(default_factory=list)  # reported events (non-converged iterations, ...), as text
    stop_reason: str | None = None  # why a complete run ended before experiment.stop (an FMU asked to terminate)
    fmu_calls: dict = field(default_factory=dict)  # {"fmi2DoStep": n, "fmi2GetFMUstate": n, ...} (cost)
    master_loop: str = "python"  # the fixed single pass in "python" or "native" (C), or "controlled"

    def step_statistics(self) -> dict:
        """``steps``, ``rejected_steps``, ``min_step_s``, ``max_step_s`` and
        ``iterations_per_step`` (``mean``, ``max``): what summary.json records."""
        return {
            "steps": self.steps,
            "rejected_steps": self.rejected_steps,
            "replayed_steps": self.replayed_steps,
            "min_step_s": self.min_step,
            "max_step_s": self.max_step,
            "iterations_per_step": {"mean": self.iterations_mean, "max": self.iterations_max},
        }

    def __getitem__(self, name):
        return self.columns[name]


class _RunState:
    """What one :meth:`Master.run` builds up: the FMU instances and their
    description, the record buffers (sized for the run), how far it got
    and how it ended."""

    def __init__(self, m):
        self.n = m.n_steps
        self.rec_names = list(m.record)
        rows = self.n // m.record_every + 2  # + the last completed step of an interrupted run
        if m.controlled:  # one row per record time and the stop time
            rows = int(math.ceil((m.stop - m.start) / (m.record_every * m.step) * (1 + _WHOLE))) + 3
        elif m.last_step is not None:
            rows += 1
        self.times = np.full(rows, np.nan)
        self.data = np.full((rows, len(self.rec_names)), np.nan)
        self.controlled = m.controlled
        self.k_rec = 0  # rows recorded
        self.done = 0  # communication steps completed
        self.complete = False
        self.error = None
        self.interrupted = False
        self.instances = {}
        self.units = {}
        self.info = {}
        self.io = None
        self.bar = None
        self.typed = False
        self.loop = "python"  # which implementation ran the fixed single-pass loop
        self.prog = _Progress(t=m.start)

    def take_controlled_counts(self) -> None:
        """An adaptive or iterated run's steps and rows are counted by its
        progress record: take them over where the run ended."""
        if self.controlled:
            self.done, self.k_rec = self.prog.done, self.prog.k_rec


class Master:
    """Fixed-step co-simulation master.

    Parameters
    ----------
    fmus : dict name -> path
    parameters : dict name -> {variable: value}
        Set after ``fmi2SetupExperiment``, before initialisation.
    links : list of Link
    start, stop, step : float
        Start time, stop time and communication step [s].
    scheme : "gauss-seidel" or "jacobi"
    order : list of instance names (Gauss-Seidel order; default: as given)
    record : list of "instance.variable" (Real outputs) to record
    record_every : int
        Record every n-th communication point (decimation); 1 = every step.
    progress : bool
        Show a progress bar (tqdm, stderr).
    step_control : "fixed" (default) or "adaptive"
        Adaptive: ``tolerance`` (relative, on the Real link values),
        ``min_step`` and ``max_step`` [s] (default ``step / 10`` and
        ``10 step``); ``step`` is the first step. Every FMU must declare
        ``canGetAndSetFMUstate`` and ``canHandleVariableCommunicationStepSize``.
    coupling_iterations : int
        Passes per communication step at most (1: one pass, today's
        master); ``coupling_tolerance`` (relative) ends them,
        ``coupling_relaxation`` (0 < w <= 1) relaxes the iterate.
    native_loop : None, True or False
        The fixed single pass in C (:mod:`orchestrator.engine.native_loop`): by
        default when every FMU is a standalone export or a pythonfmu FMU;
        ``True`` for any FMUs (tests), ``False`` never. Same results either
        way.
    unzipdirs : dict name -> folder
        An unpacked copy of an instance's FMU to run from (kept after the
        run; e.g. :func:`orchestrator.fmubuild.standalone.unpacked`); the others are
        unpacked into a temporary folder per instance.
    """

    #: single-pass adaptive steps: save FMU states only before steps likely to be rejected and replay from
    #: the last checkpoint on a rejection without one (False: save before every step; set per instance when
    #: a replay does not reproduce its steps)
    lazy_checkpoints = True

    def __init__(
        self,
        fmus,
        links,
        start=0.0,
        stop=1.0,
        step=1e-3,
        parameters=None,
        scheme="gauss-seidel",
        order=None,
        record=(),
        record_every=1,
        progress=False,
        echo=True,
        abort_after=None,
        step_control="fixed",
        tolerance=1e-2,
        min_step=None,
        max_step=None,
        coupling_iterations=1,
        coupling_tolerance=1e-6,
        coupling_relaxation=1.0,
        native_loop=None,
        unzipdirs=None,
    ):
        if scheme not in SCHEMES:
            raise ValueError(f"scheme must be one of {SCHEMES}, got {scheme!r}")
        if not (step > 0 and math.isfinite(step)):
            raise ValueError(f"communication step must be > 0 s, got {step!r}")
        if not stop > start:
            raise ValueError(f"stop time ({stop}) must be after start time ({start})")
        self.fmu_paths = dict(fmus)
        self.links = list(links)
        self.start, self.stop, self.step = float(start), float(stop), float(step)
        self.parameters = parameters or {}
        self.scheme = scheme
        self.order = list(order) if order else list(self.fmu_paths)
        if sorted(self.order) != sorted(self.fmu_paths):
            raise ValueError(f"order {self.order} must list every instance exactly once: {list(self.fmu_paths)}")
        self.record = list(record)
        self.record_every = max(1, int(record_every))
        self.progress = progress
        self.echo = echo
        self.abort_after = abort_after  # testing aid: raise KeyboardInterrupt after n steps
        self.native_loop = native_loop  # None: the C loop for standalone and pythonfmu FMUs; False: never; True: always
        self.unzipdirs = dict(unzipdirs or {})  # instance -> an unpacked copy of its FMU to use (kept)
        # the last step is shortened to land on the stop time where needed (if every FMU can take it: see run)
        self.n_steps, self.last_step = split_steps(self.start, self.stop, self.step)
        if self.n_steps < 1:
            raise ValueError("the experiment is shorter than one communication step")
        self._set_control(
            step_control, tolerance, min_step, max_step, coupling_iterations, coupling_tolerance, coupling_relaxation
        )
        too_big = run_size_problems(self.n_steps, self.record_every, len(self.record))
        if too_big:  # refused before the recording buffers are allocated
            raise ValueError("; ".join(too_big))

    def _set_control(self, step_control, tolerance, min_step, max_step, iterations, ctol, relaxation):
        """Check and keep the step-control and iteration settings; a bad one
        is a ``ValueError`` naming the setting, its value and what is valid."""
        if step_control not in STEP_CONTROLS:
            raise ValueError(f"step_control must be one of {STEP_CONTROLS}, got {step_control!r}")
        self.step_control = step_control
        if not (isinstance(iterations, int) and not isinstance(iterations, bool) and iterations >= 1):
            raise ValueError(f"coupling_iterations must be an integer >= 1, got {iterations!r}")
        if not (isinstance(ctol, (int, float)) and math.isfinite(ctol) and ctol >= 0):
            raise ValueError(f"coupling_tolerance must be a number >= 0, got {ctol!r}")
        if not (isinstance(relaxation, (int, float)) and 0 < relaxation <= 1):
            raise ValueError(f"coupling_relaxation must be in (0, 1], got {relaxation!r}")
        self.coupling_iterations, self.coupling_tolerance = iterations, float(ctol)
        self.coupling_relaxation = float(relaxation)
        self.tolerance = float(tolerance)
        self.min_step = self.max_step = self.step
        if step_control != "adaptive":
            return
        min_step = self.step / 10 if min_step is None else min_step
        max_step = self.step * 10 if max_step is None else max_step
        for key, v in (("tolerance", tolerance), ("min_step", min_step), ("max_step", max_step)):
            if not (isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v > 0):
                raise ValueError(f"{key} must be a positive number, got {v!r}")
        if not min_step <= self.step <= max_step:
            raise ValueError(
                f"step ({self.step:g} s) must lie in [min_step, max_step] = [{min_step:g}, {max_step:g}] s"
            )
        ratio = self.record_every * self.step / min_step
        if abs(ratio - round(ratio)) > _WHOLE * max(1.0, ratio):
            raise ValueError(
                f"the record interval ({self.record_every * self.step:g} s) must be a whole multiple of "
                f"min_step ({min_step:g} s): adaptive steps are whole multiples of min_step and land on every "
                "record time they can reach"
            )
        self.min_step, self.max_step = float(min_step), float(max_step)

    @property
    def controlled(self) -> bool:
        """Whether the run needs the controlled loop (adaptive or iterated)."""
        return self.step_control == "adaptive" or self.coupling_iterations > 1

    # -- checks ---------------------------------------------------------------

    @staticmethod
    def check_links(instances, links, warnings=None):
        """Every problem with the links, as messages (both ends exist,
        causality, type). Units are not checked as a problem: a link from a
        variable with a unit to one without is accepted (as FMPy, libcosim
        and Ecos do); one between two different units goes to ``warnings``
        (a list), since the value is passed on unconverted."""
        problems = []
        seen_inputs = {}
        for ln in links:
            a, b = instances.get(ln.src), instances.get(ln.dst)
            if a is None:
                problems.append(f"connection {ln}: unknown instance {ln.src!r}")
            if b is None:
                problems.append(f"connection {ln}: unknown instance {ln.dst!r}")
            if a is None or b is None:
                continue
            va, vb = a.variables.get(ln.src_var), b.variables.get(ln.dst_var)
            if va is None:
                problems.append(f"connection {ln}: {ln.src} has no variable {ln.src_var!r}")
            if vb is None:
                problems.append(f"connection {ln}: {ln.dst} has no variable {ln.dst_var!r}")
            if va is None or vb is None:
                continue
            if va.causality != "output":
                problems.append(
                    f"connection {ln}: {ln.src}.{ln.src_var} has causality {va.causality!r}, expected 'output'"
                )
            if vb.causality != "input":
                problems.append(
                    f"connection {ln}: {ln.dst}.{ln.dst_var} has causality {vb.causality!r}, expected 'input'"
                )
            if va.type != vb.type:
                problems.append(f"connection {ln}: type {va.type} -> {vb.type} differ")
            if va.unit and vb.unit and va.unit != vb.unit and warnings is not None:
                warnings.append(
                    f"connection {ln}: units {va.unit} -> {vb.unit} differ; the value is passed on unconverted "
                    "(a unit on one side only is taken as the same quantity)"
                )
            key = (ln.dst, ln.dst_var)
            if key in seen_inputs:
                problems.append(f"connection {ln}: input {ln.dst}.{ln.dst_var} is already driven by {seen_inputs[key]}")
            seen_inputs[key] = str(ln)
        return problems

    # -- the algorithm ------------------------------------------------------------

    def run(self) -> Result:
        """Co-simulate: open the FMUs, initialise them in FMI order, step them
        to the stop time (fixed steps, or :meth:`_run_controlled`) and return
        what was recorded. A failure, an interrupt or an FMU that ends the
        simulation ends the run with the steps done so far (:class:`Result`
        says which); nothing is raised."""
        t_wall = _time.perf_counter()
        st = _RunState(self)
        with contextlib.ExitStack() as stack:
            interrupt = stack.enter_context(_deferred_interrupt())
            try:
                self._open(st, stack)
                self._initialise(st)
                if self.progress:
                    from tqdm.auto import tqdm  # a widget in Jupyter, text elsewhere

                    st.bar = tqdm(
                        total=st.n, unit="step", desc="co-simulation", file=sys.stderr, mininterval=0.5, leave=False
                    )
                    stack.callback(st.bar.close)
                if interrupt:
                    raise KeyboardInterrupt
                if self.controlled:
                    st.prog.k_rec = st.k_rec
                    self._run_controlled(st.io, st.instances, st.times, st.data, st.prog, interrupt, st.bar)
                    st.done, st.k_rec = st.prog.done, st.prog.k_rec
                else:
                    self._fixed_steps(st, interrupt)
                st.complete = True
            except KeyboardInterrupt:
                st.interrupted = True
                st.take_controlled_counts()
                st.error = (
                    f"interrupted at t = {self._time_after(st.done, st.prog):.6g} s after {st.done} of {st.n} steps"
                )
            except CosimError as exc:
                st.take_controlled_counts()
                self._ended_by_fmu_error(st, exc)
            except Exception as exc:  # noqa: BLE001 - an FMU or FMPy failure outside a wrapped call
                st.take_controlled_counts()
                t = self._time_after(st.done, st.prog)
                st.error = f"co-simulation failed at t = {t:.6g} s: {type(exc).__name__}: {exc}"
        return self._result(st, _time.perf_counter() - t_wall)

    def _open(self, st, stack) -> None:
        """Load every FMU (not instantiated yet) into ``st.instances`` and
        check the links, records and parameters against their variables;
        :class:`CosimError` listing every problem."""
        for name, path in self.fmu_paths.items():
            inst = FmuInstance(path, name, echo=self.echo, instantiate=False, unzipdir=self.unzipdirs.get(name))
            stack.callback(inst.close)
            st.instances[name] = inst
            st.prog.events += [f"warning: instance {name!r}: {w}" for w in reading_warnings(inst.md)]
            st.info[name] = {
                "path": str(path),
                "model": inst.md.modelName,
                "version": inst.md.version,
                "guid": inst.md.guid,
                "generation_tool": inst.md.generationTool,
            }
        instances = st.instances
        link_warnings = []
        problems = self.check_links(instances, self.links, link_warnings)
        st.prog.events += [f"warning: {w}" for w in link_warnings]
        for full in st.rec_names:
            iname, _, vname = full.partition(".")
            if iname not in instances or vname not in instances[iname].variables:
                problems.append(f"record: unknown variable {full!r}")
            else:
                st.units[full] = instances[iname].variables[vname].unit or ""
        problems += self._parameter_problems(instances)
        problems += self._capability_problems(instances)
        if problems:
            raise CosimError("cannot set up the co-simulation:\n  " + "\n  ".join(problems))

    def _parameter_problems(self, instances) -> list:
        """Why a parameter value cannot be set (unknown instance or variable, a
        constant of another value, a variable that is neither parameter nor input)."""
        problems = []
        for iname, pars in self.parameters.items():
            if iname not in instances:
                problems.append(f"parameters for unknown instance {iname!r}")
                continue
            for pname in pars:
                v = instances[iname].variables.get(pname)
                if v is None:
                    problems.append(f"{iname}: no variable {pname!r} to set")
                elif v.constant and not v.is_start(pars[pname]):
                    problems.append(constant_problem(f"{iname}.{pname}", v, pars[pname]))
                elif v.constant:
                    pass  # its value already (a standalone FMU's value fixed at export): nothing to set
                elif v.causality not in ("parameter", "input"):
                    problems.append(
                        f"{iname}.{pname} has causality {v.causality!r}; only parameters and inputs can be set"
                    )
        return problems

    def _initialise(self, st) -> None:
        """FMI 2.0's set-up sequence, as FMPy, libcosim and Ecos call it:
        instantiate, set up the experiment, then the start values and
        parameters (an FMU may reset its variables in fmi2SetupExperiment, as
        20-sim's do), then initialisation; the initial outputs propagated in
        order around it; the first record row at the start time."""
        instances, t0 = st.instances, self.start
        for name in self.order:
            inst = instances[name]
            inst.instantiate()
            inst.call("setupExperiment", inst.slave.setupExperiment, startTime=t0, stopTime=self.stop, time=t0)
            for pname, value in self.parameters.get(name, {}).items():
                if not inst.variables[pname].constant:
                    inst.set_value(pname, value, time=t0)
            inst.call("enterInitializationMode", inst.slave.enterInitializationMode, time=t0)
            inst.initialized = True
        _refused_in_initialisation(instances, self.order, t0)
        st.typed = any(instances[ln.src].variables[ln.src_var].type != "Real" for ln in self.links) or any(
            instances[r.partition(".")[0]].variables[r.partition(".")[2]].type != "Real" for r in st.rec_names
        )
        io = st.io = (_TypedIO if st.typed else _FastIO)(instances, self.links, st.rec_names, self.order)
        io.initial_exchange(t0)
        for name in self.order:
            inst = instances[name]
            inst.call("exitInitializationMode", inst.slave.exitInitializationMode, time=t0)
        _refused_in_initialisation(instances, self.order, t0)
        io.initial_exchange(t0)
        io.read_point(t0)
        st.times[0] = t0
        st.data[0] = io.record_row()
        st.k_rec = 1

    def _fixed_steps(self, st, interrupt) -> None:
        """Every communication step at the fixed step: in C
        (:mod:`orchestrator.engine.native_loop`, a chunk of steps per call)
        where it applies, else in Python; then the shortened last step that
        lands on the stop time. ``st.done`` and ``st.k_rec`` follow the steps
        even when an interrupt or a failure ends them."""
        h, t0, n, every = self.step, self.start, st.n, self.record_every
        io, times, data, bar = st.io, st.times, st.data, st.bar
        n_full = n - 1 if self.last_step is not None else n
        done, k_rec = st.done, st.k_rec
        try:
            native = None if st.typed else self._native_loop(io, st.instances)
            if native is not None:
                st.loop = "native"
                if isinstance(interrupt, _InterruptFlag):  # Ctrl-C in an FMU's Python code ends the chunk
                    interrupt.cell = native.stop
                from orchestrator.engine.native_loop import CHUNK

                while done < n_full:
                    count = min(CHUNK, n_full - done)
                    if self.abort_after is not None:
                        count = max(1, min(count, self.abort_after - done))
                    done, k_rec, failed = native.run(t0, h, done, count, every, times, data, k_rec)
                    if failed is not None:
                        raise failed
                    if bar is not None:
                        bar.update(min(count, n - bar.n))
                    if interrupt or self.abort_after is not None and done >= self.abort_after:
                        if done % every:  # the last completed step, recorded
                            times[k_rec] = t0 + done * h
                            data[k_rec] = native.record_row()
                            k_rec += 1
                        raise KeyboardInterrupt
                native.sync()
            jacobi = self.scheme == "jacobi"
            order = self.order
            for k in range(0 if native is None else n_full, n_full):
                t = t0 + k * h
                # io holds every instance's outputs at t_k (read at the end of the last step)
                if jacobi:
                    for name in order:
                        io.set_inputs(name, t, live=False)
                    for name in order:
                        io.do_step(name, t, h)
                else:
                    for name in order:
                        io.set_inputs(name, t, live=True)
                        io.do_step(name, t, h)
                t1 = t0 + (k + 1) * h
                io.read_point(t1)
                done = k + 1
                if done % every == 0:
                    times[k_rec] = t1
                    data[k_rec] = io.record_row()
                    k_rec += 1
                if bar is not None and (k & 255) == 0:
                    bar.update(min(256, n - bar.n))
                if interrupt or self.abort_after is not None and done >= self.abort_after:
                    if done % every:  # the last completed step, recorded
                        times[k_rec] = t1
                        data[k_rec] = io.record_row()
                        k_rec += 1
                    raise KeyboardInterrupt
            if self.last_step is not None:  # shortened to land on the stop time
                self._pass(io, t0 + n_full * h, self.last_step)
                io.read_point(self.stop)
                done = n
                times[k_rec] = self.stop
                data[k_rec] = io.record_row()
                k_rec += 1
        finally:
            st.done, st.k_rec = done, k_rec

    def _ended_by_fmu_error(self, st, exc) -> None:
        """A status worse than fmi2Warning: fmi2Discard from fmi2DoStep with
        the FMU's fmi2Terminated is a clean, complete end (the FMU asks to end
        the simulation); anything else ends the run with ``st.error``."""
        if not (exc.status == 2 and exc.call == "fmi2DoStep" and exc.instance in st.instances):
            st.error = str(exc)
            return
        terminated, last = _after_discard(st.instances[exc.instance])
        if not terminated:
            st.error = (
                f"{exc}; fmi2Discard"
                + (f" (last successful time {last:.6g} s)" if last is not None else "")
                + " cannot be retried at a fixed step: step_control = 'adaptive' repeats the step "
                "shorter from the saved state"
            )
            return
        st.complete = True
        end = self._time_after(st.done, st.prog)
        if not self.controlled and len(st.instances) == 1 and st.io is not None and last is not None and last > end:
            # one FMU, at its last successful time: that point is recorded, as FMPy does
            st.io.read_point(last)
            st.times[st.k_rec], st.data[st.k_rec] = last, st.io.record_row()
            st.k_rec, end = st.k_rec + 1, last
        st.prog.stop_reason = _stop_reason(exc, last, end)

    def _result(self, st, wall_time: float) -> Result:
        """The :class:`Result` of a run that ended (the rows recorded, the FMUs'
        logs, the step statistics)."""
        h, n, done, k_rec, prog = self.step, st.n, st.done, st.k_rec, st.prog
        messages = {name: inst.labelled_log() for name, inst in st.instances.items()}
        cols = {nm: st.data[:k_rec, i].copy() for i, nm in enumerate(st.rec_names)}
        for nm, table in getattr(st.io, "strings", {}).items():  # String records: recorded as indices into their texts
            cols[nm] = np.array(["" if math.isnan(x) else table[int(x)] for x in cols[nm]], dtype=object)
        if not self.controlled and done:
            used = ([h] if done > (self.last_step is not None and done == n) else []) + (
                [self.last_step] if self.last_step is not None and done == n else []
            )
            prog.h_min, prog.h_max = min(used), max(used)
        return Result(
            time=st.times[:k_rec].copy(),
            columns=cols,
            units=st.units,
            complete=st.complete,
            steps=done,
            wall_time=wall_time,
            error=st.error,
            fmu_info=st.info,
            messages=messages,
            interrupted=st.interrupted,
            rejected_steps=prog.rejected,
            replayed_steps=prog.replayed,
            min_step=prog.h_min,
            max_step=prog.h_max,
            iterations_mean=(prog.passes / prog.done) if self.controlled and prog.done else 1.0,
            iterations_max=prog.passes_max if self.controlled and prog.done else 1,
            events=list(prog.events),
            stop_reason=prog.stop_reason,
            fmu_calls=prog.calls if self.controlled else {"fmi2DoStep": done * len(self.order)},
            master_loop="controlled" if self.controlled else st.loop,
        )

    def _native_loop(self, io, instances):
        """The C loop (:mod:`orchestrator.engine.native_loop`) when every FMU is a
        standalone export or a pythonfmu FMU and the library is at hand,
        else ``None``."""
        if self.native_loop is False:
            return None
        from orchestrator.engine import native_loop

        if self.native_loop is None and not native_loop.wanted(instances):
            return None
        fn = native_loop.library()
        if fn is None:
            return None
        return native_loop.NativeLoop(fn, io, self.order, self.scheme == "jacobi")

    def _time_after(self, done, prog) -> float:
        """The simulation time after ``done`` completed steps."""
        if self.controlled:
            return prog.t
        if self.last_step is not None and done >= self.n_steps:
            return self.stop
        return self.start + done * self.step

    def _capability_problems(self, instances) -> list:
        """What the FMUs cannot do that this run needs: a shortened last step
        or adaptive steps (``canHandleVariableCommunicationStepSize``), saving
        and restoring state for rollback and iteration (``canGetAndSetFMUstate``)."""
        P = []
        for name, inst in instances.items():
            missing = binary_problem(inst.unzipdir, inst.md, inst.path.name)
            if missing:
                P.append(f"instance {name!r}: {missing}")
            cs = inst.md.coSimulation
            variable = bool(cs.canHandleVariableCommunicationStepSize)
            if self.last_step is not None and not variable and self.step_control == "fixed":
                P.append(shortened_step_problem(name, inst.path.name, self.start, self.stop, self.step))
            if self.step_control == "adaptive" and not variable:
                P.append(
                    f"step_control = 'adaptive' needs variable communication steps, but instance {name!r} "
                    f"({inst.path.name}) declares canHandleVariableCommunicationStepSize = false; use "
                    "step_control = 'fixed'"
                )
            if (self.step_control == "adaptive" or self._iterated) and not cs.canGetAndSetFMUstate:
                what = "step_control = 'adaptive'" if self.step_control == "adaptive" else "coupling_iterations > 1"
                P.append(
                    f"{what} repeats steps from a saved FMU state, but instance {name!r} ({inst.path.name}) "
                    "declares canGetAndSetFMUstate = false; use step_control = 'fixed' and coupling_iterations = 1 "
                    "(a fixed step, one pass)"
                )
        ends = [str(ln) for ln in self.links if ln.end_of_step]
        if ends and self.coupling_iterations < 2:
            P.append(
                f"links read at the end of the step (iterate = true, or input_timing = 'end'): {', '.join(ends[:3])}"
                f"{' ...' if len(ends) > 3 else ''}; they need coupling_iterations > 1 (the step is repeated "
                "until the end values agree); or set iterate = false, input_timing = 'start' on their FMUs"
            )
        return P

    @property
    def _iterated(self) -> bool:
        """Whether iterative coupling has a link to iterate (``Link.iterate``
        or ``Link.end_of_step``); without one every step is one pass."""
        return self.coupling_iterations > 1 and any(ln.iterate or ln.end_of_step for ln in self.links)

    # -- one coupling pass and the controlled loop ---------------------------------------

    def _pass(self, io, t, h, iterate=None, prog=None, skip=()):
        """One pass of the coupling scheme from ``t`` over ``h``; with
        ``iterate`` (source -> the iterate of its end-of-step values) the
        iterated links hold the mean of their start and iterated end values.
        ``skip``: instances already stepped over this step in an earlier pass
        and left there (:meth:`_FastIO.without_inputs`)."""
        order = [n for n in self.order if n not in skip] if skip else self.order
        if prog is not None:
            prog.calls["fmi2DoStep"] += len(order)
        if self.scheme == "jacobi":
            for name in order:
                io.set_inputs(name, t, live=False)
                if iterate is not None:
                    io.set_iterated(name, t, iterate)
            for name in order:
                io.do_step(name, t, h)
        else:
            for name in order:
                io.set_inputs(name, t, live=True)
                if iterate is not None:
                    io.set_iterated(name, t, iterate)
                io.do_step(name, t, h)

    def _run_controlled(self, io, instances, times, data, prog, interrupt, bar):
        """The adaptive and/or iterated loop (see docs/orchestrator.md).

        Time is ``t0 + K q`` with an integer ``K`` and the quantum ``q`` =
        ``min_step`` (adaptive) or ``step``; a step is ``m`` quanta. A step
        never passes a record time: it ends on the last one it reaches, and
        record times inside a longer step are interpolated (``_inside``: the
        parabola through its two ends and the point before). The last step ends on the stop time."""
        adaptive = self.step_control == "adaptive"
        t0 = self.start
        q = self.min_step if adaptive else self.step
        span = (self.stop - t0) / q
        whole = abs(span - round(span)) <= _WHOLE * max(1.0, span)
        K_stop = int(round(span)) if whole else int(math.ceil(span))
        R = int(round(self.record_every * self.step / q))
        M = max(1, int(math.floor(self.max_step / q * (1 + _WHOLE)))) if adaptive else 1
        # step sizes on a ladder (powers of two of min_step below the record interval, of the record interval
        # above it): few distinct sizes, so that FMUs that discretise per step size can reuse their matrices
        ladder = sorted({2**i for i in range(40) if 2**i < R} | {R * 2**i for i in range(40) if R * 2**i <= M}) or [1]
        ladder = [x for x in ladder if x <= M] or [1]

        def on_ladder(m_want):
            return max([x for x in ladder if x <= m_want] or [1])

        m = on_ladder(max(1, int(round(self.step / q)))) if adaptive else 1

        def t_of(K):
            return self.stop if K >= K_stop else t0 + K * q

        # the coupling variables: every Real link source but the rates that go with a linked value (the road's
        # rate with its elevation, the seat velocity and acceleration with its displacement): a channel's error
        # shows in its value, its derivatives' one order lower in h would set the step alone (class C road)
        pairs = io.link_pairs(values_only=True)
        # records that change only at events (Integer, Enumeration, Boolean, String; a discrete Real) hold their
        # value from the step's start at record times inside it: interpolated they would take values between
        held = np.array([_held(instances, r) for r in self.record], dtype=bool)
        loop = io.iterated_pairs(self.scheme == "jacobi") if self.coupling_iterations > 1 else []
        ends = io.has_end_links()
        # scale of each coupling variable: the range it has covered so far (a static offset, the occupant's
        # weight in the seat force, says nothing about the error that matters), at least 1e-3 of its nominal
        # value (FMI, default 1) so that a variable at rest does not ask for the smallest step for its rounding
        floor = 1e-3 * np.array([_nominal(instances[s_], io.read_names[s_][j]) for s_, j in pairs])
        lo = hi = io.pick(pairs)
        row0 = io.record_row()
        # the communication point before the step's start (none yet): its time, recorded row and every
        # instance's values (the slope of the predictors and the parabola of the records inside a step)
        t_before = row_before = before = None
        t_before2 = before2 = None  # and the point before that (the predictor of the end-of-step links)
        tol = self.tolerance
        # FMU states: iterative coupling repeats every step from its saved state, so it saves one before every
        # step. A single-pass adaptive run (lazy_checkpoints) saves a checkpoint only before a step that may
        # well be rejected (longer than the last, or after an estimate above half the tolerance, or 16 steps
        # on); a rejected step without one goes back to the last checkpoint and replays the steps since with
        # the same sizes, which reproduces them exactly (docs/orchestrator.md, "Adaptive communication step")
        lazy = adaptive and self.coupling_iterations == 1
        # without adaptive steps and nothing to iterate no step is ever repeated: no state is saved
        states = adaptive or bool(loop)
        if self.coupling_iterations > 1 and not loop:
            prog.events.append(
                f"coupling_iterations = {self.coupling_iterations}, but no link is iterated (none marked iterate, "
                "none on a loop read at the end of the step): one pass per step"
            )
        ckpt = None  # (FMU states, the master's values, time) of the last checkpoint
        since = []  # the steps accepted since it: (t, h, t1)
        err, m_last = 0.0, 0
        K = 0
        try:
            while K < K_stop:
                m_try = min(m, M, K_stop - K)
                g = ((K + m_try) // R) * R
                if g > K:
                    m_try = g - K
                t = t_of(K)
                start = {n: v.copy() for n, v in io.start_values.items()}
                if states and (
                    not (lazy and self.lazy_checkpoints)
                    or ckpt is None
                    or m_try > m_last
                    or err > 0.5 * tol
                    or len(since) >= 16
                ):
                    ckpt, since = self._checkpoint(io, ckpt, start, t, prog), []
                u0 = io.pick(pairs)
                u_before, h_before = (u0, 1.0) if before is None else (io.pick(pairs, before), t - t_before)
                while True:
                    t1 = t_of(K + m_try)
                    hk = t1 - t if K + m_try >= K_stop and not whole else m_try * q
                    guess = None
                    if ends:  # the end values the first pass hands the end-of-step links (the start values for
                        # the first step): the parabola through the last three points, the line through two
                        guess = _extrapolated(hk, t, start, t_before, before, t_before2, before2)
                    # a checkpoint from before t may still be restored: the FMUs must keep what that needs
                    io.no_prior = ckpt is None or ckpt[2] >= t
                    try:
                        passes, converged, residual = self._iterate(
                            io, instances, ckpt[0] if ckpt else None, start, t, hk, t1, loop, prog, guess
                        )
                    except CosimError as exc:
                        if not (exc.status == 2 and exc.call == "fmi2DoStep"):
                            raise
                        terminated, last = _after_discard(instances[exc.instance])
                        if terminated and last is not None and t < last < t1 and ckpt is not None and adaptive:
                            # the FMU got as far as its last successful time: every FMU is taken there from the
                            # saved state, that point recorded, and the run ends on it
                            ckpt, since = self._roll_back(io, instances, ckpt, since, start, t, prog)
                            io.no_prior = True
                            try:
                                self._iterate(io, instances, ckpt[0], start, t, last - t, last, loop, prog)
                            except CosimError:
                                raise exc from None  # it cannot get there again: the results end at t
                            row1 = io.record_row()
                            gk = (K // R + 1) * R
                            while t_of(gk) < last * (1 - _WHOLE):
                                times[prog.k_rec] = t_of(gk)
                                data[prog.k_rec] = _inside(t_of(gk), t_before, row_before, t, row0, last, row1, held)
                                prog.k_rec, gk = prog.k_rec + 1, gk + R
                            times[prog.k_rec], data[prog.k_rec] = last, row1
                            prog.k_rec += 1
                            prog.done, prog.t = prog.done + 1, last
                            prog.h_min = min(prog.h_min or math.inf, last - t)
                            prog.h_max = max(prog.h_max or 0.0, last - t)
                            prog.stop_reason = _stop_reason(exc, last, last)
                            return
                        if terminated or not (adaptive and m_try > 1):
                            raise
                        prog.events.append(
                            f"t = {t:.6g} s: instance {exc.instance!r} discarded a step of {t1 - t:.6g} s; "
                            "repeated shorter from the saved state"
                        )
                        ckpt, since = self._roll_back(io, instances, ckpt, since, start, t, prog)
                        prog.rejected += 1
                        m_try = on_ladder(m_try // 2)
                        continue
                    u1 = io.pick(pairs)
                    # local error: the actual end values against their linear extrapolation (second order)
                    predicted = u0 + (u0 - u_before) * ((t1 - t) / h_before)
                    lo1, hi1 = np.minimum(lo, u1), np.maximum(hi, u1)
                    err = float(np.max(np.abs(u1 - predicted) / np.maximum(floor, hi1 - lo1))) if pairs else 0.0
                    if adaptive and err > tol and m_try > 1:
                        ckpt, since = self._roll_back(io, instances, ckpt, since, start, t, prog)
                        prog.rejected += 1
                        m_try = on_ladder(min(m_try - 1, int(m_try * max(0.2, 0.9 * math.sqrt(tol / err)))))
                        continue
                    break
                if not converged:
                    prog.events.append(
                        f"t = {t:.6g} s: coupling iteration did not converge in {passes} passes "
                        f"(residual {residual:.3g} > coupling_tolerance {self.coupling_tolerance:g})"
                    )
                    prog.not_converged += 1
                lo, hi = lo1, hi1
                since.append((t, hk, t1))
                m_last = m_try
                hh = t1 - t
                prog.h_min = hh if prog.h_min is None else min(prog.h_min, hh)
                prog.h_max = hh if prog.h_max is None else max(prog.h_max, hh)
                prog.passes += passes
                prog.passes_max = max(prog.passes_max, passes)
                K1 = K + m_try
                row1 = io.record_row()
                first = (K // R + 1) * R
                for gk in range(first, K1, R):  # record times inside the step: the parabola through its ends and
                    tr = t_of(gk)  # the point before (the line through its ends for the first step)
                    times[prog.k_rec] = tr
                    data[prog.k_rec] = _inside(tr, t_before, row_before, t, row0, t1, row1, held)
                    prog.k_rec += 1
                if K1 % R == 0 or K1 >= K_stop:
                    times[prog.k_rec] = t1
                    data[prog.k_rec] = row1
                    prog.k_rec += 1
                t_before2, before2 = t_before, before
                t_before, row_before, before = t, row0, start
                row0 = row1
                K = K1
                prog.done += 1
                prog.t = t1
                if adaptive:
                    grow = 2.0 if err == 0 else min(2.0, max(0.2, 0.9 * math.sqrt(tol / err)))
                    # no forced climb to the next rung: a rung doubles the step and the estimate grows as h^2, so a
                    # step taken with a factor below 2 would be rejected (it was: one rejection per accepted step)
                    m = on_ladder(int(m_try * grow))
                if bar is not None and (prog.done & 255) == 0:
                    bar.update(0)
                if interrupt or self.abort_after is not None and prog.done >= self.abort_after:
                    if not (K1 % R == 0 or K1 >= K_stop):
                        times[prog.k_rec] = t1
                        data[prog.k_rec] = row1
                        prog.k_rec += 1
                    raise KeyboardInterrupt
        finally:
            if ckpt is not None:
                io.free_states(ckpt[0])

    def _checkpoint(self, io, old, start, t, prog):
        """Every instance's state saved at ``t`` with the master's values
        ``start`` (the previous checkpoint's states freed)."""
        if old is not None:
            io.free_states(old[0])
        states = io.save_states(t)
        prog.calls["fmi2GetFMUstate"] += len(self.order)
        prog.calls["fmi2FreeFMUstate"] += len(self.order)
        return states, start, t

    def _roll_back(self, io, instances, ckpt, since, start, t, prog):
        """Back to the start ``t`` of the step being tried (master values
        ``start``): the checkpoint, and a replay of the steps accepted since
        it, which must give ``start`` again bit for bit (else the FMUs are not
        deterministic: a reported event, and checkpoints before every step from
        then on). Returns the checkpoint to go on from and its step list."""
        states, ck_start, ck_t = ckpt
        self._restore(io, instances, states, ck_start, ck_t, prog)
        if not since:
            return ckpt, since
        for tt, hh, tt1 in since:
            io.no_prior = tt <= ck_t  # the checkpoint at ck_t stays restorable
            self._pass(io, tt, hh, prog=prog)
            io.read_point(tt1)
        prog.replayed += len(since)
        same = all(np.array_equal(io.start_values[n], start[n]) for n in start)
        if not same:
            prog.events.append(
                f"t = {t:.6g} s: replaying {len(since)} steps from the checkpoint at t = {ck_t:.6g} s did not "
                "reproduce them exactly (an FMU is not deterministic); checkpoints before every step from here"
            )
            self.lazy_checkpoints = False
            io.start_values = {n: v.copy() for n, v in start.items()}
        return self._checkpoint(io, ckpt, start, t, prog), []

    def _restore(self, io, instances, saved, start, t, prog, keep=()):
        """Every instance back to its saved state, the master's values to those
        at the start of the step; ``keep``: instances left where they are,
        stepped to the end of the step (their outputs there stay live)."""
        prog.calls["fmi2SetFMUstate"] += len(self.order) - len(keep)
        io.restore_states(saved, t, keep)
        io.start_values = {n: v.copy() for n, v in start.items()}
        live = {n: io.live[n] for n in keep if n in io.live}
        io.stepped.clear()
        io.live.clear()
        io.touched.clear()
        io.stepped.update(keep)
        io.live.update(live)

    def _iterate(self, io, instances, saved, start, t, h, t1, loop, prog, predicted=None):
        """One communication step, repeated from the saved state until the
        iterated links' end values agree to ``coupling_tolerance``; returns
        ``(passes, converged, residual)``. ``predicted``: the end values the
        first pass hands the end-of-step links (``Link.end_of_step``)."""
        self._pass(io, t, h, iterate=predicted, prog=prog)
        io.read_point(t1)
        if not loop:
            return 1, True, 0.0
        end = io.pick(loop)
        if predicted is not None:  # the first pass ran on predicted end values: the same test as between passes
            residual = _change(end, io.pick(loop, predicted), io.pick(loop, start))
            if residual <= self.coupling_tolerance:
                return 1, True, residual
        hat = {n: v.copy() for n, v in io.start_values.items()}
        residual = math.inf
        # an instance without inputs steps the same in every pass: stepped once, it stays at the step's end
        keep = io.without_inputs()
        for j in range(2, self.coupling_iterations + 1):
            self._restore(io, instances, saved, start, t, prog, keep)
            self._pass(io, t, h, iterate=hat, prog=prog, skip=keep)
            io.read_point(t1)
            new = io.pick(loop)
            residual = _change(new, end, io.pick(loop, start))
            if residual <= self.coupling_tolerance:
                return j, True, residual
            w = self.coupling_relaxation
            for n, v in io.start_values.items():
                hat[n] = hat[n] + w * (v - hat[n])
            end = new
        return self.coupling_iterations, False, residual


def _change(new, old, at_start) -> float:
    """The largest change ``|new - old|`` of the iterated values relative to
    their magnitude, ``max(|new|, |at_start|)`` (0 where both are zero): what
    ``coupling_tolerance`` bounds."""
    denom = np.maximum(np.abs(new), np.abs(at_start))
    d = np.abs(new - old)
    return float(np.max(np.where(denom > 0, d / np.where(denom > 0, denom, 1.0), 0.0)))


def _extrapolated(h, t, now, tb, before, tbb, before2) -> dict:
    """Every instance's values extrapolated to ``t + h`` from those at ``t``
    (``now``), ``tb`` (``before``) and ``tbb`` (``before2``): the Lagrange
    parabola through the three points, the line through the last two when
    there is no third, ``now`` itself when there is no second (``None``
    values: not there yet). Times [s]."""
    out = {n: v.copy() for n, v in now.items()}
    if before is None:
        return out
    a = t - tb
    if before2 is None:
        for n, v in out.items():
            v += (v - before[n]) * (h / a)
        return out
    b = t - tbb  # the nodes at 0, -a, -b relative to t; the Lagrange weights at h
    w0 = (h + a) * (h + b) / (a * b)
    w1 = -h * (h + b) / (a * (b - a))
    w2 = h * (h + a) / (b * (b - a))
    for n, v in out.items():
        out[n] = w0 * v + w1 * before[n] + w2 * before2[n]
    return out


def _refused_in_initialisation(instances, order, t0):
    """Raise the failure of the instance that first logged an error while
    setting up (ties: the first in ``order``). An FMU may refuse a value
    there and still return ``fmi2OK`` (pythonfmu's binary always does; ours
    until the first ``fmi2DoStep``, for libcosim's sake, see
    docs/native_hosts.md): its outputs then read NaN, the instances it feeds
    refuse those in turn, and the run would stop later, away from the
    reason."""
    failed = [instances[name] for name in order if instances[name].errors()]
    if failed:
        first = min(failed, key=lambda inst: inst.first_error_ns or 0)
        raise first.failure("initialisation", "refused a value", t0, status=3)


def _inside(tr, tb, rb, t0, r0, t1, r1, held=None):
    """Recorded values at ``tr`` inside the step ``[t0, t1]`` from those at
    its ends (``r0``, ``r1``) and at the point before, ``tb`` (``rb``; ``None``:
    none): the Lagrange parabola through the three points, else the line
    through the two ends. The parabola's error is third order in the step
    (the line's second: a 5 Hz sine recorded at 1 ms inside 4 ms steps loses
    0.17 % of its r.m.s. to the line). Where ``held`` (a mask of the
    columns) is true, the value at ``t0`` held (discrete records)."""
    if rb is None:
        w = (tr - t0) / (t1 - t0)
        out = (1.0 - w) * r0 + w * r1
    else:
        lb = (tr - t0) * (tr - t1) / ((tb - t0) * (tb - t1))
        l0 = (tr - tb) * (tr - t1) / ((t0 - tb) * (t0 - t1))
        l1 = (tr - tb) * (tr - t0) / ((t1 - tb) * (t1 - t0))
        out = lb * rb + l0 * r0 + l1 * r1
    if held is not None and held.any():
        out = np.where(held, r0, out)
    return out


def _held(instances, record) -> bool:
    """Whether a record changes only at events (held, not interpolated,
    inside a step): an Integer, Enumeration, Boolean or String, or a Real of
    variability other than continuous."""
    iname, _, vname = record.partition(".")
    v = instances[iname].variables[vname]
    return v.type != "Real" or (v.variability or "continuous") != "continuous"


def _nominal(inst, name) -> float:
    """The ``nominal`` attribute of a Real variable (1 when not given)."""
    for v in inst.md.modelVariables:
        if v.name == name:
            try:
                return abs(float(v.nominal)) if v.nominal not in (None, "") else 1.0
            except (TypeError, ValueError):
                return 1.0
    return 1.0


@dataclass
class _Progress:
    done: int = 0  # accepted communication steps
    t: float = 0.0  # simulation time after them [s]
    k_rec: int = 0
    rejected: int = 0
    h_min: float | None = None
    h_max: float | None = None
    passes: int = 0
    passes_max: int = 0
    replayed: int = 0  # steps replayed from a checkpoint (lazy checkpoints)
    not_converged: int = 0
    events: list = field(default_factory=list)
    stop_reason: str | None = None
    calls: dict = field(default_factory=lambda: dict.fromkeys(_COUNTED, 0))


_COUNTED = ("fmi2DoStep", "fmi2GetFMUstate", "fmi2SetFMUstate", "fmi2FreeFMUstate")


def _stop_reason(exc, last, end) -> str:
    """``stop_reason`` of a run that an FMU ended (``fmi2Discard`` with
    ``fmi2Terminated``): who, in which step, its last successful time and
    where the results end [s]."""
    return (
        f"instance {exc.instance!r} asked to terminate (fmi2Discard, fmi2Terminated) in the "
        f"step from t = {exc.time:.6g} s"
        + (f" (its last successful time: {last:.6g} s)" if last is not None else "")
        + f"; the results end at t = {end:.6g} s"
    )


def _after_discard(inst):
    """``(terminated, last_successful_time)`` of an instance whose step
    returned ``fmi2Discard``, asked through ``fmi2GetBooleanStatus(fmi2Terminated)``
    and ``fmi2GetRealStatus(fmi2LastSuccessfulTime)``; ``None`` for an
    answer the FMU does not give. An inquiry that returns ``fmi2Error``
    leaves the instance in FMI 2.0's error state (no ``fmi2Terminate``)."""
    out = []
    for fn, kind in ((inst.slave.getBooleanStatus, _TERMINATED), (inst.slave.getRealStatus, _LAST_SUCCESSFUL_TIME)):
        try:
            out.append(fn(kind))
        except Exception as exc:  # noqa: BLE001 - an FMU that does not answer
            status = getattr(exc, "status", None)
            if isinstance(status, int) and status >= 3:
                inst.failed_status = max(inst.failed_status, status)
            out.append(None)
    return out[0], out[1]


@contextlib.contextmanager
def _deferred_interrupt():
    """While the master runs, Ctrl-C (SIGINT) only sets a flag, which the
    run loop checks after every communication step: the interrupt is
    recognised as one wherever it lands (otherwise a KeyboardInterrupt
    raised inside an FMU's Python code becomes that FMU's fmi2Fatal). A
    second Ctrl-C before the step ends interrupts at once. Yields the flag
    (a list, true once interrupted). Only in the main thread, and only
    where Python's default handler is installed."""
    import signal
    import threading

    flag = _InterruptFlag()
    if threading.current_thread() is not threading.main_thread():
        yield flag
        return
    RUNNING_INTERRUPT_FLAGS.append(flag)  # for a SIGTERM handler (the CLI's) to stop the run as Ctrl-C does
    try:
        if signal.getsignal(signal.SIGINT) is not signal.default_int_handler:
            yield flag
            return

        def handler(signum, frame):
            defer_interrupt(flag, signum)

        previous = signal.signal(signal.SIGINT, handler)
        try:
            yield flag
        finally:
            signal.signal(signal.SIGINT, previous)
    finally:
        RUNNING_INTERRUPT_FLAGS.remove(flag)


#: the interrupt flags of the master runs in progress in the main thread (see :func:`_deferred_interrupt`)
RUNNING_INTERRUPT_FLAGS: list = []


class _InterruptFlag(list):
    """The flag of :func:`_deferred_interrupt` (true once interrupted) and,
    while the native loop runs, its stop cell (``cell``, a ctypes int the C
    loop reads after every step), set together by :func:`defer_interrupt`."""

    cell = None


def defer_interrupt(flag: list, signum: int) -> None:
    """An interrupt (``signum``) of a run whose flag is ``flag``: the first
    sets the flag (the run stops after its step; the native loop's too,
    through the flag's ``cell``), a second raises ``KeyboardInterrupt`` at
    once."""
    if flag:
        raise KeyboardInterrupt
    flag.append(signum)
    cell = getattr(flag, "cell", None)
    if cell is not None:
        cell.value = 1


class _FastIO:
    """The master's hot path: raw ctypes calls of fmi2GetReal / fmi2SetReal /
    fmi2DoStep with preallocated buffers (FMPy's Python wrappers allocate on
    every call). At each communication point every instance's link-source and
    recorded outputs are read once; Gauss-Seidel "live" links read a source
    again right after it stepped."""

    def __init__(self, instances, links, record, order):
        from ctypes import c_double, c_uint

        self.instances = instances
        self.order = order
        self.fn = {}
        self.state_fn = {}
        for name, inst in instances.items():
            f = inst.slave._functions
            self.fn[name] = (inst.slave.component, f["fmi2GetReal"], f["fmi2SetReal"], f["fmi2DoStep"])
            if "fmi2GetFMUstate" in f:  # the controlled loop's raw state calls (FMPy's wrappers cost ~5 us each)
                self.state_fn[name] = (f["fmi2GetFMUstate"], f["fmi2SetFMUstate"], f["fmi2FreeFMUstate"])
        # per instance: the Real outputs read at every point (link sources + recorded)
        reads = {name: [] for name in instances}
        for ln in links:
            if ln.src_var not in reads[ln.src]:
                reads[ln.src].append(ln.src_var)
        for full in record:
            iname, _, vname = full.partition(".")
            if vname not in reads[iname]:
                reads[iname].append(vname)
        self.read_names = reads
        self.read_vr, self.read_buf, self.values = {}, {}, {}
        for name, names in reads.items():
            m = len(names)
            self.read_vr[name] = (c_uint * m)(*[instances[name].var(v).vr for v in names])
            self.read_buf[name] = (c_double * m)()
            self.values[name] = np.ctypeslib.as_array(self.read_buf[name]) if m else np.zeros(0)
        self.pos = {name: {v: i for i, v in enumerate(names)} for name, names in reads.items()}
        # record row gather
        self.rec = [(iname, self.pos[iname][vname]) for iname, _, vname in (r.partition(".") for r in record)]
        # inputs per destination
        self.inputs = {}
        for name in instances:
            lst = [ln for ln in links if ln.dst == name]
            m = len(lst)
            vr = (c_uint * m)(*[instances[name].var(ln.dst_var).vr for ln in lst])
            buf = (c_double * m)()
            src = [(ln.src, self.pos[ln.src][ln.src_var], ln.start_of_step) for ln in lst]
            groups = {}  # (source, live?) -> (destination positions, source positions)
            for i, (sname, j, sos) in enumerate(src):
                d, js = groups.setdefault((sname, not sos), ([], []))
                d.append(i)
                js.append(j)
            groups = [(sname, live, np.array(d), np.array(js)) for (sname, live), (d, js) in groups.items()]
            self.inputs[name] = (m, vr, buf, np.ctypeslib.as_array(buf) if m else np.zeros(0), src, lst, groups)
        self.start_values = {}
        self.stepped = set()
        self.touched = set()  # instances whose inputs were set after they stepped
        # Gauss-Seidel live reads: a source's current outputs after it stepped
        self.live = {}

    def _status(self, name, call, status, t):
        if status > 1:  # fmi2Warning = 1 is fine
            raise self.instances[name].failure(call, f"returned {status_label(status)}", t, status=status)

    def read(self, name, t):
        c, get, _s, _d = self.fn[name]
        m = len(self.read_names[name])
        if m:
            self._status(name, "fmi2GetReal", get(c, self.read_vr[name], m, self.read_buf[name]), t)
        return self.values[name]

    def read_point(self, t):
        """Outputs of every instance at the communication point ``t``. A
        source read live after its step (Gauss-Seidel) and not touched since
        already holds them."""
        for name in self.order:
            if name in self.live and name not in self.touched:
                self.values[name][:] = self.live[name]
            else:
                self.read(name, t)
        self.start_values = {name: v.copy() for name, v in self.values.items()}
        self.stepped.clear()
        self.live.clear()
        self.touched.clear()

    def record_row(self):
        return np.array([self.start_values[i][j] for i, j in self.rec])

    def set_inputs(self, name, t, live):
        m, vr, buf, arr, _src, lst, groups = self.inputs[name]
        if not m:
            return
        for sname, link_live, d, js in groups:
            if live and link_live and sname in self.stepped:
                v = self.live.get(sname)
                if v is None:
                    v = self.live[sname] = self.read(sname, t).copy()
                arr[d] = v[js]
            else:
                arr[d] = self.start_values[sname][js]
        if not math.isfinite(float(arr.sum())):
            bad = [str(lst[i]) for i in range(m) if not np.isfinite(arr[i])]
            raise CosimError(
                f"instance {name!r}: input not finite at t = {t:.6g} s: {', '.join(bad)}",
                instance=name,
                call="fmi2SetReal",
                time=t,
            )
        c, _g, setr, _d = self.fn[name]
        self._status(name, "fmi2SetReal", setr(c, vr, m, buf), t)
        if name in self.stepped:
            self.touched.add(name)

    #: fmi2DoStep's noSetFMUStatePriorToCurrentPoint: false while a state saved before the step's start may be
    #: restored (a lazy checkpoint of the controlled loop)
    no_prior = True

    def do_step(self, name, t, h):
        c, _g, _s, step = self.fn[name]
        self._status(name, "fmi2DoStep", step(c, t, h, 1 if self.no_prior else 0), t)
        self.stepped.add(name)

    # -- for the controlled loop (not used by the fixed single pass) ------------------

    def save_states(self, t) -> dict:
        """``fmi2GetFMUstate`` of every instance: name -> its state handle."""
        saved = {}
        try:
            for name in self.order:
                state = c_void_p()
                self._status(name, "fmi2GetFMUstate", self.state_fn[name][0](self.fn[name][0], byref(state)), t)
                saved[name] = state
        except BaseException:
            self.free_states(saved)
            raise
        return saved

    def restore_states(self, saved, t, keep=()):
        for name in self.order:
            if name not in keep:
                self._status(name, "fmi2SetFMUstate", self.state_fn[name][1](self.fn[name][0], saved[name]), t)

    def without_inputs(self) -> frozenset:
        """The instances no link feeds: every pass of a step hands them the
        same (no) inputs, so a repeated pass would step them to the same
        state and outputs."""
        return frozenset(n for n in self.order if not self.inputs[n][0])

    def free_states(self, saved):
        """``fmi2FreeFMUstate`` of every saved state; a failure is not raised
        (the step's outcome, good or bad, is already decided)."""
        for name, state in saved.items():
            with contextlib.suppress(Exception):
                self.state_fn[name][2](self.fn[name][0], byref(state))

    def link_pairs(self, values_only=False):
        """``(source, position)`` of every Real link's source value, once each;
        ``values_only``: leaving out the links that carry a time derivative of
        another link into the same FMU (``Link.rate``)."""
        out = []
        for name in self.instances:
            for ln, (sname, j, _sos) in zip(self.inputs[name][5], self.inputs[name][4]):
                if values_only and ln.rate:
                    continue
                if (sname, j) not in out:
                    out.append((sname, j))
        return out

    def iterated_pairs(self, jacobi=False):
        """``(source, position)`` of the sources of the iterated links: those
        marked ``Link.iterate`` and the end-of-step links whose source has not
        stepped when their destination is set (Jacobi: all; Gauss-Seidel:
        a source at or after the destination in the order)."""
        out = []
        rank = {n: i for i, n in enumerate(self.order)}
        for name in self.instances:
            for ln, (sname, j, _sos) in zip(self.inputs[name][5], self.inputs[name][4]):
                fed = ln.end_of_step and (jacobi or rank[sname] >= rank[name])
                if (ln.iterate or fed) and (sname, j) not in out:
                    out.append((sname, j))
        return out

    def has_end_links(self):
        return any(ln.end_of_step for name in self.instances for ln in self.inputs[name][5])

    def pick(self, pairs, values=None):
        """The values at ``pairs`` from ``values`` (default: the point last read)."""
        values = self.start_values if values is None else values
        return np.array([values[s][j] for s, j in pairs], dtype=float)

    def set_iterated(self, name, t, hat):
        """Set the iterated links into ``name`` to the mean of their source's
        value at the start of the step and the iterate ``hat`` of its end;
        an end-of-step link whose source has not stepped in this pass to
        ``hat`` itself (one whose source has holds its live value)."""
        m, vr, buf, arr, src, lst, _groups = self.inputs[name]
        hit = False
        for i, ln in enumerate(lst):
            sname, j, _sos = src[i]
            if ln.end_of_step:
                if sname not in self.stepped:
                    arr[i] = hat[sname][j]
                    hit = True
            elif ln.iterate:
                arr[i] = 0.5 * (self.start_values[sname][j] + hat[sname][j])
                hit = True
        if hit:
            c, _g, setr, _d = self.fn[name]
            self._status(name, "fmi2SetReal", setr(c, vr, m, buf), t)

    def initial_exchange(self, t):
        """During initialisation: propagate outputs to inputs in order."""
        for name in self.order:
            m, vr, buf, arr, src, _lst, _groups = self.inputs[name]
            if not m:
                continue
            for i, (sname, j, _sos) in enumerate(src):
                arr[i] = self.read(sname, t)[j]
            c, _g, setr, _d = self.fn[name]
            self._status(name, "fmi2SetReal", setr(c, vr, m, buf), t)


class _TypedIO(_FastIO):
    """:class:`_FastIO` for Real values, and each other type through its own
    calls (``fmi2GetInteger``/``fmi2SetInteger`` for Integer and
    Enumeration, ``...Boolean``, ``...String``; FMPy's typed wrappers):
    value references are unique per type only, so an Integer must never be
    read as the Real of the same number. Typed link values follow the same
    timing as Real ones (start of step, or live under Gauss-Seidel); typed
    records are numbers (Boolean: 0 or 1), a String record the index of its
    text in :attr:`strings` (``{"instance.variable": [texts]}``, each text
    once), turned into the texts when the run ends. Used only when a link or
    record is not a Real; the all-Real path stays :class:`_FastIO`."""

    def __init__(self, instances, links, record, order):
        def real(iname, vname):
            return instances[iname].variables[vname].type == "Real"

        super().__init__(
            instances,
            [ln for ln in links if real(ln.src, ln.src_var)],
            [r for r in record if real(*r.split(".", 1))],
            order,
        )
        self.record_all = [tuple(r.split(".", 1)) for r in record]
        self.typed_links = [ln for ln in links if not real(ln.src, ln.src_var)]
        self.typed_reads = {name: [] for name in instances}
        for ln in self.typed_links:
            if ln.src_var not in self.typed_reads[ln.src]:
                self.typed_reads[ln.src].append(ln.src_var)
        for iname, vname in self.record_all:
            if not real(iname, vname) and vname not in self.typed_reads[iname]:
                self.typed_reads[iname].append(vname)
        self.typed_start = {}
        self.strings = {f"{i}.{v}": [] for i, v in self.record_all if instances[i].variables[v].type == "String"}
        self._string_index = {name: {} for name in self.strings}

    def _get(self, name, names, t):
        inst = self.instances[name]
        kinds = "/".join(sorted({inst.variables[v].type for v in names}))
        return inst.call(f"fmi2Get{kinds}({', '.join(names)})", inst.get, *names, time=t)

    def _set_typed(self, ln, value, t):
        inst = self.instances[ln.dst]
        v = inst.variables[ln.dst_var]
        inst.call(f"fmi2Set{v.type}({ln.dst_var})", lambda: inst.set(**{ln.dst_var: value}), time=t)

    def without_inputs(self) -> frozenset:
        return frozenset(n for n in super().without_inputs() if not any(ln.dst == n for ln in self.typed_links))

    def read_point(self, t):
        super().read_point(t)
        for name, names in self.typed_reads.items():
            if names:
                for v, x in zip(names, self._get(name, names, t)):
                    self.typed_start[(name, v)] = x

    def set_inputs(self, name, t, live):
        stepped_before = set(self.stepped)
        super().set_inputs(name, t, live)
        hit = False
        for ln in self.typed_links:
            if ln.dst != name:
                continue
            if live and not ln.start_of_step and ln.src in stepped_before:
                value = self._get(ln.src, [ln.src_var], t)[0]
            else:
                value = self.typed_start[(ln.src, ln.src_var)]
            self._set_typed(ln, value, t)
            hit = True
        if hit and name in self.stepped:
            self.touched.add(name)

    def initial_exchange(self, t):
        super().initial_exchange(t)
        for name in self.order:
            for ln in self.typed_links:
                if ln.dst == name:
                    self._set_typed(ln, self._get(ln.src, [ln.src_var], t)[0], t)

    def record_row(self):
        row = []
        for iname, vname in self.record_all:
            if self.instances[iname].variables[vname].type == "Real":
                row.append(self.start_values[iname][self.pos[iname][vname]])
            elif self.instances[iname].variables[vname].type == "String":
                text, full = self.typed_start[(iname, vname)], f"{iname}.{vname}"
                index = self._string_index[full]
                if text not in index:
                    index[text] = len(self.strings[full])
                    self.strings[full].append(text)
                row.append(float(index[text]))
            else:
                row.append(float(self.typed_start[(iname, vname)]))
        return np.array(row, dtype=float)
