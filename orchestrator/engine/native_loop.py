"""The master's fixed-step single-pass loop in C, for runs whose FMUs are all
standalone C FMUs (:mod:`orchestrator.fmubuild.standalone`) or pythonfmu FMUs.

With standalone FMUs a communication step's FMU work is a few microseconds;
the Python loop of :meth:`orchestrator.engine.master.Master.run` (``_FastIO``: a
ctypes call per ``fmi2SetReal``/``fmi2DoStep``/``fmi2GetReal``, numpy
gathers, the record row) costs several times that. ``native_loop.c`` runs
the same loop (Gauss-Seidel or Jacobi, ``start_of_step`` and live links,
decimated recording) in C, calling the FMI functions FMPy loaded, in chunks
of :data:`CHUNK` steps; between chunks the master checks Ctrl-C, the testing
aid ``abort_after`` and the progress bar, as it does between steps. The C
loop only copies values, so results are the Python loop's bit for bit, and a
failure (a status worse than ``fmi2Warning``, an input that is not finite)
raises the Python loop's :class:`~orchestrator.engine.fmuhost.CosimError`.

Used when every instance is a standalone FMU or a pythonfmu FMU, the run is
fixed-step with one pass, every link and record is a Real, and a C compiler
is found (the library is compiled once per source into
``<FMU folder>/master/``, as the standalone export compiles its FMUs);
otherwise the Python loop runs. ``RIDECOMFORT_NATIVE_LOOP=0`` forces the
Python loop (A/B comparisons).

pythonfmu FMUs: their step is their own Python code, called by pythonfmu's
binary, which takes the interpreter lock itself for every FMI call
(``PyGILState_Ensure``). The Python loop calls it through ctypes with the
lock released just the same, so the C loop makes the same calls in the same
order under the same conditions; what it saves is the Python loop's own
work per step (about half of a pythonfmu run's time: the gathers, the
checks and three ctypes calls per instance). Another C FMU (neither kind)
keeps the Python loop: only these two kinds are tested with the C loop.
"""

from __future__ import annotations

import ctypes
import functools
import hashlib
import math
import os
import subprocess
from pathlib import Path

import numpy as np

from orchestrator.engine.files import ENV_OUT, build_folder, find_compiler, make_private_folder, source_checkout_at

__all__ = ["CHUNK", "ENV", "PYTHONFMU_TOOL", "SOURCE", "NativeLoop", "library", "wanted"]

SOURCE = Path(__file__).resolve().with_name("native_loop.c")
#: the generationTool of a standalone C FMU's model description (orchestrator.fmubuild.standalone writes it; the
#: run's fmu_build and this loop tell the builds apart by it: such FMUs and pythonfmu ones are run by the C loop)
STANDALONE_GENERATION_TOOL = "ridecomfort standalone (orchestrator.standalone)"
#: "0": always the Python loop
ENV = "RIDECOMFORT_NATIVE_LOOP"
#: communication steps per call into C (Ctrl-C and the progress bar are checked between calls)
CHUNK = 1024
_CALLS = ("fmi2SetReal", "fmi2DoStep", "fmi2GetReal")
_NOT_FINITE = 3


class _Plan(ctypes.Structure):
    _fields_ = [
        ("n", ctypes.c_int),
        ("jacobi", ctypes.c_int),
        ("comp", ctypes.POINTER(ctypes.c_void_p)),
        ("get", ctypes.POINTER(ctypes.c_void_p)),
        ("set", ctypes.POINTER(ctypes.c_void_p)),
        ("step", ctypes.POINTER(ctypes.c_void_p)),
        ("read_off", ctypes.POINTER(ctypes.c_int)),
        ("read_vr", ctypes.POINTER(ctypes.c_uint)),
        ("in_off", ctypes.POINTER(ctypes.c_int)),
        ("in_vr", ctypes.POINTER(ctypes.c_uint)),
        ("in_src", ctypes.POINTER(ctypes.c_int)),
        ("in_src_inst", ctypes.POINTER(ctypes.c_int)),
        ("in_live", ctypes.POINTER(ctypes.c_int)),
        ("n_rec", ctypes.c_int),
        ("rec_src", ctypes.POINTER(ctypes.c_int)),
        ("values", ctypes.POINTER(ctypes.c_double)),
        ("live", ctypes.POINTER(ctypes.c_double)),
        ("inputs", ctypes.POINTER(ctypes.c_double)),
    ]


class _Outcome(ctypes.Structure):
    _fields_ = [
        ("done", ctypes.c_long),
        ("k_rec", ctypes.c_long),
        ("instance", ctypes.c_int),
        ("call", ctypes.c_int),
        ("status", ctypes.c_int),
        ("time", ctypes.c_double),
    ]


def _compile(dest: Path) -> None:
    cc = find_compiler()
    if cc is None:
        raise RuntimeError("no C compiler (looked for $CC, cc, gcc, clang)")
    own = Path(__file__).resolve().parents[1]  # never into the package's own folders
    if dest.resolve().is_relative_to(own):
        raise RuntimeError(
            f"the compiled master loop would go to {dest}, inside the package folder {own}: "
            f"set ${ENV_OUT} to a folder outside it"
        )
    make_private_folder(dest.parent)
    tmp = dest.with_name(f".{dest.name}.{os.getpid()}.tmp")
    cmd = [cc, "-shared", "-fPIC", "-O2", "-ffp-contract=off", "-o", str(tmp), str(SOURCE), "-lm"]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=120, check=False)
    if r.returncode != 0 or not tmp.is_file():
        raise RuntimeError(f"{' '.join(cmd)} failed (exit {r.returncode}): {r.stderr.strip()[-1000:]}")
    os.replace(tmp, dest)  # atomic: parallel workers compiling at once each install a whole library


@functools.lru_cache(maxsize=1)
def _library(digest: str):
    from orchestrator.engine.files import cached_entry_ok, record_digest, sha256_file

    path = (
        build_folder(source_checkout_at(Path(__file__).resolve().parents[2]))
        / "master"
        / f"native_loop-{digest[:16]}.so"
    )
    if not cached_entry_ok(path):  # missing, truncated, changed or in a folder others can write: compiled again
        _compile(path)
        record_digest(path, sha256_file(path))
    lib = ctypes.CDLL(str(path))
    fn = lib.rc_fixed_steps_until
    fn.restype = ctypes.c_int
    fn.argtypes = [
        ctypes.POINTER(_Plan),
        ctypes.c_double,
        ctypes.c_double,
        ctypes.c_long,
        ctypes.c_long,
        ctypes.c_long,
        ctypes.c_void_p,
        ctypes.c_void_p,
        ctypes.POINTER(_Outcome),
        ctypes.POINTER(ctypes.c_int),
    ]
    return fn


def library():
    """The compiled loop's function (compiled on first use, once per source),
    or ``None`` with the reason in :data:`last_problem` (no compiler, a failed
    compile)."""
    global last_problem
    try:
        return _library(hashlib.sha256(SOURCE.read_bytes()).hexdigest())
    except (OSError, RuntimeError, ValueError, subprocess.SubprocessError) as exc:
        last_problem = str(exc)
        return None


#: why :func:`library` returned ``None`` last (``None``: it did not)
last_problem = None


#: how the generation tool of a pythonfmu FMU's model description starts ("PythonFMU 0.7.0")
PYTHONFMU_TOOL = "PythonFMU"


def wanted(instances) -> bool:
    """Whether a fixed single-pass run of ``instances`` should use the C loop:
    every instance a standalone export or a pythonfmu FMU (its model
    description's generation tool, as :func:`orchestrator.apps.run.fmu_build`
    tells the builds apart)."""
    if os.environ.get(ENV, "").strip() == "0":
        return False

    def tested(tool) -> bool:
        return tool == STANDALONE_GENERATION_TOOL or str(tool or "").startswith(PYTHONFMU_TOOL)

    return bool(instances) and all(tested(inst.md.generationTool) for inst in instances.values())


class NativeLoop:
    """The C loop over a :class:`orchestrator.engine.master._FastIO`'s links and
    records; :meth:`run` steps, :meth:`sync` hands the values back to the
    ``_FastIO`` (for the shortened last step and everything after)."""

    def __init__(self, fn, io, order, jacobi: bool):
        self.fn, self.io, self.order = fn, io, list(order)
        #: set to 1 (by the master's Ctrl-C handler) to end :meth:`run` after the step in progress
        self.stop = ctypes.c_int(0)
        index = {name: i for i, name in enumerate(self.order)}
        read_off, vrs, start = [0], [], {}
        for name in self.order:
            start[name] = read_off[-1]
            vrs += list(io.read_vr[name])
            read_off.append(read_off[-1] + len(io.read_names[name]))
        in_off, in_vr, in_src, in_inst, in_live = [0], [], [], [], []
        self.inputs_of = {}
        for name in self.order:
            m, vr, _buf, _arr, src, lst, _groups = io.inputs[name]
            self.inputs_of[name] = (in_off[-1], lst)
            in_vr += list(vr)[:m]
            for sname, j, sos in src:
                in_src.append(start[sname] + j)
                in_inst.append(index[sname])
                in_live.append(0 if sos else 1)
            in_off.append(in_off[-1] + m)
        self.start = start
        self.read_off = read_off
        self.lists = {  # the plan as plain lists (describe())
            "order": list(self.order),
            "jacobi": 1 if jacobi else 0,
            "read_off": read_off,
            "read_vr": vrs,
            "in_off": in_off,
            "in_vr": in_vr,
            "in_src": in_src,
            "in_src_inst": in_inst,
            "in_live": in_live,
            "rec_src": [start[i] + j for i, j in io.rec],
        }
        self.values = np.zeros(max(1, read_off[-1]))
        self.live = np.zeros_like(self.values)
        self.inputs = np.zeros(max(1, in_off[-1]))
        self.rec_src = np.array([start[i] + j for i, j in io.rec], dtype=np.intc)
        self.n_rec = len(io.rec)

        def ints(x):
            return (ctypes.c_int * max(1, len(x)))(*x)

        def ptrs(x):
            return (ctypes.c_void_p * len(x))(*x)

        def addr(f):
            return ctypes.cast(f, ctypes.c_void_p).value

        fns = [io.fn[name] for name in self.order]
        self._keep = [
            ptrs([c.value if isinstance(c, ctypes.c_void_p) else c for c, _g, _s, _d in fns]),
            ptrs([addr(g) for _c, g, _s, _d in fns]),
            ptrs([addr(s) for _c, _g, s, _d in fns]),
            ptrs([addr(d) for _c, _g, _s, d in fns]),
            ints(read_off),
            (ctypes.c_uint * max(1, len(vrs)))(*vrs),
            ints(in_off),
            (ctypes.c_uint * max(1, len(in_vr)))(*in_vr),
            ints(in_src),
            ints(in_inst),
            ints(in_live),
        ]
        k = self._keep
        dp = ctypes.POINTER(ctypes.c_double)
        self.plan = _Plan(
            len(self.order),
            1 if jacobi else 0,
            k[0],
            k[1],
            k[2],
            k[3],
            k[4],
            k[5],
            k[6],
            k[7],
            k[8],
            k[9],
            k[10],
            self.n_rec,
            self.rec_src.ctypes.data_as(ctypes.POINTER(ctypes.c_int)),
            self.values.ctypes.data_as(dp),
            self.live.ctypes.data_as(dp),
            self.inputs.ctypes.data_as(dp),
        )
        for name in self.order:  # the point last read (t0)
            a = start[name]
            self.values[a : a + len(io.read_names[name])] = io.start_values[name]

    def describe(self) -> dict:
        """The plan ``native_loop.c`` runs, as plain lists (instance order,
        what each reads, where each input comes from, what is recorded): for
        another host built on the same loop (``tests/native/fmi_host_main.c``)."""
        return {k: list(v) if isinstance(v, list) else v for k, v in self.lists.items()}

    def record_row(self):
        return self.values[self.rec_src] if self.n_rec else np.zeros(0)

    def run(self, t0, h, done, count, record_every, times, data, k_rec):
        """Steps ``done .. done + count - 1`` (from ``t0 + k h``), recording
        into ``times`` and ``data`` from row ``k_rec``, fewer once
        :attr:`stop` is set; returns ``(done, k_rec, error)`` with ``error``
        the :class:`CosimError` to raise (or ``None``)."""
        out = _Outcome(done, k_rec, -1, 0, 0, 0.0)
        rc = self.fn(
            ctypes.byref(self.plan),
            t0,
            h,
            done,
            count,
            record_every,
            times.ctypes.data,
            data.ctypes.data,
            ctypes.byref(out),
            ctypes.byref(self.stop),
        )
        if rc == 0:
            return out.done, out.k_rec, None
        return out.done, out.k_rec, self._error(out)

    def _error(self, out):
        from orchestrator.engine.fmuhost import CosimError, status_label

        if out.instance < 0:
            return CosimError(f"the native master loop refused the run ({len(self.order)} instances)")
        name = self.order[out.instance]
        if out.call == _NOT_FINITE:
            a, lst = self.inputs_of[name]
            bad = [str(ln) for i, ln in enumerate(lst) if not math.isfinite(self.inputs[a + i])]
            return CosimError(
                f"instance {name!r}: input not finite at t = {out.time:.6g} s: {', '.join(bad)}",
                instance=name,
                call="fmi2SetReal",
                time=out.time,
            )
        status = out.status
        call = _CALLS[out.call]
        return self.io.instances[name].failure(call, f"returned {status_label(status)}", out.time, status=status)

    def sync(self):
        """The current point's values back into the ``_FastIO``."""
        io = self.io
        for name in self.order:
            a = self.start[name]
            io.values[name][:] = self.values[a : a + len(io.read_names[name])]
        io.start_values = {name: v.copy() for name, v in io.values.items()}
        io.stepped.clear()
        io.live.clear()
        io.touched.clear()
