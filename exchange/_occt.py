"""Process-wide OCCT state that readers and writers must control.

OCCT keeps settings in process-global statics and prints through a process-global
messenger, and cadquery changes both (its import lowers the messenger's trace level;
``importStep(unit=...)`` writes ``xstep.cascade.unit``). Every read or write in ``exchange``
goes through :func:`occt_session`, which pins those settings and keeps OCCT's console output
off stdout, so one import cannot influence the next and ``--json`` output stays clean.
"""
from __future__ import annotations

import contextlib
import ctypes
import logging
import os
import sys
from typing import Iterator

log = logging.getLogger(__name__)

_libc = None


def _flush_c_stdout() -> None:
    global _libc
    try:
        if _libc is None:
            _libc = ctypes.CDLL(None)
        _libc.fflush(None)
    except (OSError, AttributeError):  # pragma: no cover - no libc (non-POSIX)
        pass


@contextlib.contextmanager
def quiet_stdout() -> Iterator[None]:
    """Send everything written to file descriptor 1 inside the block elsewhere.

    OCCT's IGES reader and its message printers write coloured progress lines straight to
    the C-level stdout, below Python's ``sys.stdout``. They go to stderr when debug logging
    is on (useful diagnostics) and to ``/dev/null`` otherwise.
    """
    try:
        sys.stdout.flush()
    except (AttributeError, ValueError):
        pass
    _flush_c_stdout()
    try:
        saved = os.dup(1)
    except OSError:  # no fd 1 at all (embedded interpreter): nothing to protect
        yield
        return
    target = 2 if logging.getLogger("chipload").isEnabledFor(logging.DEBUG) else None
    sink = os.open(os.devnull, os.O_WRONLY) if target is None else None
    try:
        os.dup2(sink if sink is not None else target, 1)
        yield
    finally:
        _flush_c_stdout()
        os.dup2(saved, 1)
        os.close(saved)
        if sink is not None:
            os.close(sink)


def pin_statics(unit: str = "MM") -> None:
    """Initialise the STEP/IGES controllers and set the target length unit explicitly.

    ``Interface_Static.SetCVal_s`` silently does nothing before a controller has created the
    static (the reason cadquery's ``unit=`` is ignored on a process's first call), so both
    controllers are initialised first.
    """
    from OCP.IGESControl import IGESControl_Controller
    from OCP.Interface import Interface_Static
    from OCP.STEPControl import STEPControl_Controller

    STEPControl_Controller.Init_s()
    IGESControl_Controller.Init_s()
    if not Interface_Static.SetCVal_s("xstep.cascade.unit", unit):
        log.debug("could not set xstep.cascade.unit=%s", unit)


def _printers() -> list:
    """The printers of OCCT's default messenger.

    Indexed, not iterated: Python iteration over an OCCT sequence ends on an OCCT range
    exception, which costs about 1 ms (several per cross-check).
    """
    from OCP.Message import Message

    seq = Message.DefaultMessenger_s().Printers()
    return [seq.Value(i) for i in range(1, seq.Size() + 1)]


def trace_levels() -> list:
    """The trace level of every printer of OCCT's default messenger."""
    return [p.GetTraceLevel() for p in _printers()]


def set_trace_levels(levels: list) -> None:
    for printer, level in zip(_printers(), levels):
        printer.SetTraceLevel(level)


@contextlib.contextmanager
def occt_session(*, unit: str = "MM") -> Iterator[None]:
    """Pinned statics, the messenger's trace level restored afterwards, stdout kept clean."""
    with quiet_stdout():
        levels = trace_levels()
        pin_statics(unit)
        try:
            yield
        finally:
            set_trace_levels(levels)
            pin_statics("MM")
