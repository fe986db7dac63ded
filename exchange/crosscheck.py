"""Import one file independently through build123d and through cadquery, and compare.

What the cross-check catches is a difference in what the two *imports* produced (cadquery
transfers each STEP root on its own and can bring a solid in twice; build123d does not
check the reader status and turns a broken file into an empty compound...). Both results
are measured with the one exact method of :mod:`exchange.measure`; the libraries' own
volume functions are not trusted (see the corpus README).

Import paths:

* STEP: ``build123d.import_step(path)`` and ``cadquery.importers.importStep(path)``.
* IGES (neither library reads it): OCCT's XDE reader (``IGESCAFControl_Reader``) wrapped
  with ``build123d.Shape.cast``, and ``IGESControl_Reader`` wrapped with
  ``cadquery.Shape.cast``, both with chipload's unit fix-up (see ``read_iges_shape``).
* BREP: ``build123d.import_brep`` and ``cadquery.Shape.importBrep``.

Global OCCT state is pinned around each import (:func:`exchange._occt.occt_session`):
``xstep.cascade.unit`` is set to MM before each one and the messenger's trace level that
importing cadquery lowers is restored, so neither import can influence the other.

Cost. On a machine with an idle CPU, a file of :data:`PARALLEL_MIN_BYTES` or more has its
cadquery side (import + measure) run in a forked child while build123d's runs here. Otherwise
both run here, one after the other, and the second measure reuses the figures of whatever the
two imports produced with identical OCCT content (a whole shape, or a placed part of an
assembly; see ``memo`` of :func:`exchange.measure.measure`): identical content has identical
figures, so the work is saved and the comparison is not. Counts and surface types are always
computed per import, and everything that differs in any way is measured again.
"""
from __future__ import annotations

import logging
import os
from dataclasses import dataclass, field

from cam import tolerances
from exchange.errors import ReadFailed, UnsupportedFormat
from exchange.measure import COUNT_FIELDS, Measure, measure

log = logging.getLogger(__name__)

LIBRARIES = ("build123d", "cadquery")


@dataclass
class CrossCheck:
    """The outcome of :func:`crosscheck`.

    Attributes
    ----------
    path, format, units_in_file : str
    results : dict
        ``{"build123d": Measure, "cadquery": Measure}``.
    disagreements : list of dict
        One entry per differing field: ``{"field", "build123d", "cadquery"}``.
    """

    path: str
    format: str
    units_in_file: str
    results: dict
    disagreements: list = field(default_factory=list)

    @property
    def agree(self) -> bool:
        return not self.disagreements

    @property
    def valid(self) -> bool:
        """Both imports are valid shapes (an import that produced nothing is not)."""
        return all(m.valid for m in self.results.values())

    @property
    def reference(self) -> Measure:
        """The figures reported for the file: build123d's import (XDE, instances placed)."""
        return self.results["build123d"]


def _unwrap(obj, path: str, lib: str):
    """The OCP shape inside a library object; an empty result is a read failure."""
    try:
        shape = obj.wrapped
    except AssertionError:  # build123d: an empty Compound has no wrapped shape
        shape = None
    if shape is None or shape.IsNull():
        raise ReadFailed(f"not a readable file: {lib} imported nothing", path=path)
    return shape


def import_build123d(path: str, fmt: str):
    """The file as build123d imports it (an OCP shape in mm)."""
    import build123d

    from exchange._occt import occt_session
    from exchange.read import read_iges_shape

    if fmt == "STEP":
        with occt_session():
            result = build123d.import_step(path)
        return _unwrap(result, path, "build123d")
    if fmt == "IGES":
        shape, _ = read_iges_shape(path, xde=True)
        return _unwrap(build123d.Shape.cast(shape), path, "build123d")
    with occt_session():
        result = build123d.import_brep(path)
    return _unwrap(result, path, "build123d")


def import_cadquery(path: str, fmt: str):
    """The file as cadquery imports it (an OCP shape in mm)."""
    from exchange._occt import occt_session
    from exchange.read import _compound, read_iges_shape

    with occt_session():
        import cadquery  # importing it lowers OCCT's trace level: occt_session restores it

        if fmt == "STEP":
            try:
                objs = cadquery.importers.importStep(path).vals()
            except ValueError as e:
                raise ReadFailed(f"not a readable STEP file (cadquery: {e})", path=path) from e
            if not objs:
                raise ReadFailed("not a readable STEP file: cadquery imported nothing", path=path)
            shapes = [o.wrapped for o in objs]
            return shapes[0] if len(shapes) == 1 else _compound(shapes)
        if fmt == "BREP":
            return _unwrap(cadquery.Shape.importBrep(path), path, "cadquery")
    shape, _ = read_iges_shape(path, xde=False)
    return _unwrap(cadquery.Shape.cast(shape), path, "cadquery")


def _close(a: float, b: float, rel: float) -> bool:
    return abs(a - b) <= rel * max(abs(a), abs(b)) + 1e-12


def compare(a: Measure, b: Measure, *, rel: float = tolerances.CROSSCHECK_REL,
            box: float = tolerances.CROSSCHECK_BOX, names=LIBRARIES) -> list[dict]:
    """Field-by-field differences between two measures (counts and validity exactly)."""
    out = []

    def differ(name, va, vb):
        out.append({"field": name, names[0]: va, names[1]: vb})

    for k in COUNT_FIELDS:
        if getattr(a, k) != getattr(b, k):
            differ(k, getattr(a, k), getattr(b, k))
    for k in ("volume_mm3", "area_mm2"):
        if not _close(getattr(a, k), getattr(b, k), rel):
            differ(k, getattr(a, k), getattr(b, k))
    if (a.bbox_mm is None) != (b.bbox_mm is None) or (
            a.bbox_mm is not None and max(abs(x - y) for x, y in zip(a.bbox_mm, b.bbox_mm)) > box):
        differ("bbox_mm", a.bbox_mm, b.bbox_mm)
    if a.valid != b.valid:
        differ("valid", a.valid, b.valid)
    if a.surface_types != b.surface_types:
        differ("surface_types", a.surface_types, b.surface_types)
    return out


#: below this file size a fork (with its copy-on-write faults) costs more than the second core gives
#: (quiet 2-CPU machine, ``bench/exchange.py --modes``: forked is faster from ~80 kB up, slower on
#: the 18-64 kB files)
PARALLEL_MIN_BYTES = 80_000


def _others_running() -> float:
    """How many other tasks want a CPU right now.

    On Linux the running count of ``/proc/loadavg`` (a snapshot that includes the reading
    process itself, hence the ``- 1``); elsewhere the 1-minute load average. The average is not
    used on Linux because a long run of checks (a batch, the benchmark) lifts it to ~1 by
    itself and would then never fork although the second core is idle.
    """
    try:
        with open("/proc/loadavg") as f:
            return max(int(f.read().split()[3].split("/")[0]) - 1, 0)
    except (OSError, IndexError, ValueError):
        pass
    try:
        return os.getloadavg()[0]
    except OSError:
        return 0.0


def _parallel_pays(path: str) -> bool:
    """Fork only for files big enough, with a core to spare, unless CHIPLOAD_CHECK_SERIAL is set.

    Measured on the 2-CPU build machine: with the load average at 2.5-5 the forked check was
    slower than the serial one on 33 of 38 corpus files (fork and copy-on-write faults cost
    more than the second core gives), so a busy machine checks serially.
    """
    if not hasattr(os, "fork") or os.environ.get("CHIPLOAD_CHECK_SERIAL"):
        return False
    cpus = os.cpu_count() or 1
    idle = _others_running() <= cpus - 2
    return cpus > 1 and idle and os.path.getsize(path) >= PARALLEL_MIN_BYTES


def _import_and_measure(lib: str, path: str, fmt: str, memo: dict | None = None) -> Measure:
    from exchange.read import _require_surfaces

    importer = import_build123d if lib == "build123d" else import_cadquery
    try:
        shape = importer(path, fmt)
        _require_surfaces(shape, path, fmt=fmt)
        return measure(shape, memo=memo)
    except ReadFailed:
        raise
    except Exception as e:  # noqa: BLE001 - library/OCP failures become one-line read errors
        raise ReadFailed(f"{lib} import failed: {' '.join(str(e).split()) or type(e).__name__}", path=path) from e


def _start_in_child(lib: str, path: str, fmt: str):
    """Fork a process that imports and measures ``path`` with ``lib``; returns (pid, read fd).

    The child shares nothing mutable with the parent afterwards, which isolates the two
    imports completely (process-wide OCCT statics included) and lets them run on two cores.
    It reports through a pipe and leaves with ``os._exit`` (no atexit handlers, no flushing of
    buffers it inherited, so the parent's stdout stays its own). cadquery is imported in the
    parent first, so the child does not pay for it every time.
    """
    import pickle

    from exchange._occt import occt_session

    with occt_session():
        import cadquery  # noqa: F401 - imported once per process (restores the trace level after)
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:  # child: never returns
        code = 0
        try:
            from exchange.measure import forked_child

            forked_child()
            os.close(r)
            try:
                payload = ("ok", _import_and_measure(lib, path, fmt).as_dict())
            except ReadFailed as e:
                payload = ("read_failed", str(e))
            except BaseException as e:  # noqa: BLE001 - reported to the parent, never lost
                payload = ("error", f"{type(e).__name__}: {e}")
            view = memoryview(pickle.dumps(payload))
            while view:
                n = os.write(w, view)
                view = view[n:]
            os.close(w)
        except BaseException:  # noqa: BLE001
            code = 3
        finally:
            os._exit(code)
    os.close(w)
    return pid, r


def _stop_child(child) -> None:
    """Kill and reap the child (after an interrupt in the parent): no zombie is left behind."""
    import signal

    pid, r = child
    try:
        os.kill(pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    try:
        os.waitpid(pid, 0)
    except ChildProcessError:
        pass
    os.close(r)


def _collect_child(child, path: str) -> Measure:
    import pickle
    import signal

    pid, r = child
    chunks = []
    done = False
    try:
        with os.fdopen(r, "rb") as fh:
            while True:
                b = fh.read(1 << 16)
                if not b:
                    break
                chunks.append(b)
        done = True
    finally:
        if not done:  # interrupted while waiting: stop the child rather than wait for it
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        _, status = os.waitpid(pid, 0)
    if not chunks:
        if os.WIFSIGNALED(status):
            sig = os.WTERMSIG(status)
            try:
                why = signal.Signals(sig).name
            except ValueError:
                why = f"signal {sig}"
            raise ReadFailed(f"cadquery import crashed ({why})", path=path)
        raise ReadFailed(f"cadquery import process ended without a result (exit {os.waitstatus_to_exitcode(status)})",
                         path=path)
    kind, value = pickle.loads(b"".join(chunks))
    if kind == "ok":
        return Measure(**value)
    raise ReadFailed(value if kind == "read_failed" else f"cadquery import failed: {value}", path=path)


def crosscheck(path: str | os.PathLike, *, rel: float = tolerances.CROSSCHECK_REL,
               box: float = tolerances.CROSSCHECK_BOX, parallel: bool | None = None,
               memo: bool = True) -> CrossCheck:
    """Import ``path`` through build123d and through cadquery, measure both, compare.

    Parameters
    ----------
    path : path-like
        A STEP, IGES or BREP file.
    rel : float, keyword-only
        Relative tolerance for volume and area.
    box : float, keyword-only
        Absolute tolerance for each bounding-box coordinate (mm).
    parallel : bool, optional, keyword-only
        Run the cadquery import in a forked child process while build123d imports in this
        one. Default: when ``os.fork`` exists, a second CPU is idle (load average), the file
        has at least :data:`PARALLEL_MIN_BYTES` and ``CHIPLOAD_CHECK_SERIAL`` is not set. The
        results are identical either way (a test checks it). A child that crashes is
        reported as a failed cadquery import (a disagreement), never as a traceback.
    memo : bool, keyword-only
        In the serial check, let the second measure reuse the figures of whatever the two
        imports produced identically (same OCCT content, see :func:`exchange.measure.measure`):
        identical content has identical figures, so this saves the work, not the comparison.
        Default true; false measures both imports in full.

    Raises
    ------
    ReadFailed
        Missing, empty or unreadable file; a file with only curves/points.
    UnsupportedFormat
        Unknown extension, or STL (a mesh: no B-rep to cross-check).
    """
    from exchange.read import _check_file, _read_text, format_of, iges_declared_unit, step_length_units

    path = str(path)
    fmt = format_of(path)
    if fmt == "STL":
        raise UnsupportedFormat("STL holds a mesh only; the cross-check compares B-rep imports", path=path)
    _check_file(path)
    if fmt == "STEP":
        text = _read_text(path)
        if not text.lstrip().startswith("ISO-10303-21"):
            raise ReadFailed("not a STEP file (no ISO-10303-21 header)", path=path)
        units = step_length_units(text)
    elif fmt == "IGES":
        units = iges_declared_unit(_read_text(path))[0]
    else:
        units = "MM"
    if parallel is None:
        parallel = _parallel_pays(path)
    child = _start_in_child("cadquery", path, fmt) if parallel else None
    shared = {} if memo and child is None else None
    outcome: dict = {}
    try:
        outcome["build123d"] = _attempt(lambda: _import_and_measure("build123d", path, fmt, shared))
    except BaseException:  # KeyboardInterrupt and the like: do not leave the child behind
        if child is not None:
            _stop_child(child)
        raise
    outcome["cadquery"] = _attempt(lambda: _collect_child(child, path) if child is not None
                                   else _import_and_measure("cadquery", path, fmt, shared))
    failed = {lib: r for lib, r in outcome.items() if isinstance(r, ReadFailed)}
    if len(failed) == 2:
        # Both imports failed: the file is unreadable. cadquery checks the STEP reader status,
        # so its message names the real cause (build123d's only says it got nothing).
        raise failed["cadquery"] if fmt == "STEP" else failed["build123d"]
    results = {lib: (_EMPTY if isinstance(r, ReadFailed) else r) for lib, r in outcome.items()}
    diffs = [{"field": "import", **{lib: (str(r) if isinstance(r, ReadFailed) else "ok")
                                    for lib, r in outcome.items()}}] if failed else []
    diffs += compare(results["build123d"], results["cadquery"], rel=rel, box=box)
    return CrossCheck(path=path, format=fmt, units_in_file=units, results=results, disagreements=diffs)


#: the figures of an import that produced nothing (reported side by side with the other one)
_EMPTY = Measure(solids=0, shells=0, faces=0, edges=0, vertices=0, volume_mm3=0.0, area_mm2=0.0, bbox_mm=None,
                 valid=False, surface_types={})


def _attempt(fn):
    """``fn()``, or the ReadFailed it raised (so that one failed import can be reported)."""
    try:
        return fn()
    except ReadFailed as e:
        return e


def report(cc: CrossCheck) -> dict:
    """The JSON object of ``chipload check --json`` (keys fixed by the issue)."""
    ref = cc.reference
    return {
        "file": cc.path, "format": cc.format, "units_in_file": cc.units_in_file,
        **{k: getattr(ref, k) for k in COUNT_FIELDS},
        "volume_mm3": ref.volume_mm3, "area_mm2": ref.area_mm2, "bbox_mm": ref.bbox_mm,
        "valid": cc.valid, "surface_types": ref.surface_types,
        "agree": cc.agree, "disagreements": cc.disagreements,
        "libraries": {lib: m.as_dict() for lib, m in cc.results.items()},
    }


def info_report(part, m: Measure) -> dict:
    """The JSON object of ``chipload info --json``: same keys, the one reading only.

    ``agree`` is ``None`` ("not compared"), ``disagreements`` and ``libraries`` are empty:
    ``info`` reads the file once (with chipload's status-checked reader) and one reading
    compares nothing; ``check`` (or ``info --check``) does the two-library comparison, at
    about twice the cost, which is why plain ``info`` does not.
    """
    return {
        "file": part.path, "format": part.format, "units_in_file": part.units_in_file,
        **{k: getattr(m, k) for k in COUNT_FIELDS},
        "volume_mm3": m.volume_mm3, "area_mm2": m.area_mm2, "bbox_mm": m.bbox_mm,
        "valid": m.valid, "surface_types": m.surface_types,
        "agree": None, "disagreements": [], "libraries": {},
    }


__all__ = ["CrossCheck", "crosscheck", "compare", "report", "info_report", "import_build123d",
           "import_cadquery", "LIBRARIES"]
