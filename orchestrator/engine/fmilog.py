"""FMI 2.0 logger callbacks that deliver each FMU instance's messages to
that instance's handler.

FMPy's ``addLoggerProxy`` formats printf-style FMU messages in native code
(ctypes cannot pass variadic arguments), but it keeps ONE logger per
process, the one registered last: once a second instance has been set up,
every FMU's messages arrive there, and once that callback is freed the
proxy calls freed memory. So every instance here shares one logger that
lives as long as the process, and gets a token, passed as
``componentEnvironment``, which FMI 2.0 has the FMU hand back as the first
argument of every logger call; the logger dispatches on it (on the instance
name for an FMU that drops the environment).

    cb, token = make_callbacks(handler, name)   # handler(status, category, message)
    slave.instantiate(callbacks=cb, ...)
    ...
    slave.freeInstance(); release(token)
"""

from __future__ import annotations

import itertools
import threading
from ctypes import byref

__all__ = ["make_callbacks", "release"]

_handlers: dict = {}  # token -> (instance name, handler)
_tokens = itertools.count(1)
_lock = threading.Lock()
_shared = {}  # the process-wide ctypes callbacks, made on first use and never freed


def _text(b) -> str:
    if b is None:
        return ""
    return b.decode("utf-8", "replace") if isinstance(b, bytes) else str(b)


def _dispatch(component, instance_name, status, category, message):
    try:
        with _lock:
            entry = _handlers.get(component)
            if entry is None:  # an FMU that does not hand the environment back: by name, if unambiguous
                name = _text(instance_name)
                named = [e for e in _handlers.values() if e[0] == name]
                entry = named[0] if len(named) == 1 else None
        if entry is not None:
            entry[1](int(status), _text(category), _text(message))
    except Exception:  # noqa: BLE001, S110 - an exception must not unwind into the FMU's C code
        pass


def _callback_types():
    if not _shared:
        from fmpy import calloc, free
        from fmpy.fmi2 import fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE, fmi2CallbackLoggerTYPE

        _shared["logger"] = fmi2CallbackLoggerTYPE(_dispatch)
        _shared["allocate"] = fmi2CallbackAllocateMemoryTYPE(calloc)
        _shared["free"] = fmi2CallbackFreeMemoryTYPE(free)
    return _shared


def make_callbacks(handler, name=""):
    """``(fmi2CallbackFunctions, token)`` for one instance named ``name``;
    ``handler(status, category, message)`` (int, str, str) receives that
    instance's messages. Keep the callbacks object as long as the instance
    and :func:`release` the token after ``fmi2FreeInstance``."""
    from fmpy.fmi2 import fmi2CallbackFunctions

    shared = _callback_types()
    with _lock:
        token = next(_tokens)
        _handlers[token] = (str(name), handler)
    cb = fmi2CallbackFunctions()
    cb.logger = shared["logger"]
    cb.allocateMemory = shared["allocate"]
    cb.freeMemory = shared["free"]
    cb.componentEnvironment = token
    try:
        from fmpy.logging import addLoggerProxy

        addLoggerProxy(byref(cb))
    except Exception:  # noqa: BLE001, S110 - without the proxy messages arrive unformatted
        pass
    return cb, token


def release(token) -> None:
    """Forget an instance's handler (after ``fmi2FreeInstance``)."""
    with _lock:
        _handlers.pop(token, None)
