"""One forked helper process, kept for the later jobs of the process that started it.

The cross-check runs its cadquery side here while build123d's runs in the caller. Forking
once per check cost 10-40 ms on a small file: after a fork both processes take a
copy-on-write fault on every page of the (large, OCCT-laden) heap they write to. A helper
kept alive pays those faults once, at its first job.

Channels (all pipes, created before the fork):

* ``jobs`` / ``replies``: length-prefixed pickles, caller -> helper and helper -> caller;
* ``tasks``: a queue of 4-byte task numbers that *both* processes read, non-blocking. A read
  of 4 bytes from a pipe takes exactly one number, and each number reaches one reader only,
  so the two processes share out a job's tasks as each becomes free, with no lock.

The helper ignores SIGINT (the caller decides what an interrupt stops), leaves with
``os._exit`` and ends when the caller closes ``jobs`` (at exit, without waiting for it, or on
:func:`stop`, which reaps it). A
process forked from the caller forgets the helper (``os.register_at_fork``), so it never
talks to a helper that is not its own.
"""
from __future__ import annotations

import atexit
import os
import pickle
import signal
import struct

_LEN = struct.Struct("<Q")
_TASK = struct.Struct("<I")
#: task numbers the queue holds at once (4 bytes each; a pipe holds 64 KiB on Linux)
MAX_QUEUED = 8192


class Gone(Exception):
    """The helper ended (crashed or exited) before it answered; ``str`` says how."""


def _read_exact(fd: int, n: int) -> bytes | None:
    chunks, got = [], 0
    while got < n:
        b = os.read(fd, min(n - got, 1 << 20))
        if not b:
            return None
        chunks.append(b)
        got += len(b)
    return b"".join(chunks)


def send(fd: int, obj) -> None:
    data = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    view = memoryview(_LEN.pack(len(data)) + data)
    while view:
        view = view[os.write(fd, view):]


def recv(fd: int):
    """The next object on ``fd``; raises EOFError when the other end is closed."""
    head = _read_exact(fd, _LEN.size)
    data = None if head is None else _read_exact(fd, _LEN.unpack(head)[0])
    if data is None:
        raise EOFError
    return pickle.loads(data)


def claim(fd: int) -> int | None:
    """Take the next task number from the queue, or None when it is empty."""
    try:
        b = os.read(fd, _TASK.size)
    except BlockingIOError:
        return None
    return _TASK.unpack(b)[0] if len(b) == _TASK.size else None


class Worker:
    """A forked process running ``serve(job, worker)`` for each job sent to it.

    In the helper, ``serve`` talks back with :meth:`reply` and :meth:`receive` and takes
    queued tasks with :meth:`claim`; in the caller the same methods talk to the helper.
    """

    def __init__(self, serve, *, setup=None):
        jobs_r, jobs_w = os.pipe()
        replies_r, replies_w = os.pipe()
        tasks_r, tasks_w = os.pipe()
        os.set_blocking(tasks_r, False)
        pid = os.fork()
        if pid == 0:  # the helper: never returns
            code = 0
            try:
                signal.signal(signal.SIGINT, signal.SIG_IGN)
                os.close(jobs_w)
                os.close(replies_r)
                os.close(tasks_w)
                self._in, self._out, self._tasks_r, self._tasks_w = jobs_r, replies_w, tasks_r, -1
                if setup is not None:
                    setup()
                while True:
                    try:
                        job = recv(jobs_r)
                    except EOFError:
                        break
                    serve(job, self)
            except BaseException:  # noqa: BLE001 - nothing may escape into the caller's code
                code = 3
            finally:
                os._exit(code)
        os.close(jobs_r)
        os.close(replies_w)
        self.pid, self.owner = pid, os.getpid()
        self._in, self._out, self._tasks_r, self._tasks_w = replies_r, jobs_w, tasks_r, tasks_w
        self.alive = True

    # both sides
    def reply(self, obj) -> None:
        send(self._out, obj)

    def receive(self):
        """The next message from the other side; in the caller, :class:`Gone` if the helper ended."""
        try:
            return recv(self._in)
        except EOFError:
            if self._tasks_w < 0:  # the helper: the caller is gone
                raise
            raise Gone(self._reap()) from None

    def claim(self) -> int | None:
        return claim(self._tasks_r)

    # caller side
    def queue(self, n: int) -> None:
        """Put task numbers ``0 .. n-1`` in the queue (at most :data:`MAX_QUEUED`)."""
        assert 0 <= n <= MAX_QUEUED
        if n:
            data = memoryview(struct.pack(f"<{n}I", *range(n)))
            while data:
                data = data[os.write(self._tasks_w, data):]

    def _reap(self) -> str:
        """Wait for the ended helper; how it ended, in words."""
        self.alive = False
        self._close()
        try:
            _, status = os.waitpid(self.pid, 0)
        except ChildProcessError:
            return "ended"
        if os.WIFSIGNALED(status):
            sig = os.WTERMSIG(status)
            try:
                return f"crashed ({signal.Signals(sig).name})"
            except ValueError:
                return f"crashed (signal {sig})"
        return f"ended without a result (exit {os.waitstatus_to_exitcode(status)})"

    def _close(self) -> None:
        for name in ("_in", "_out", "_tasks_r", "_tasks_w"):
            fd = getattr(self, name)
            if fd >= 0:
                try:
                    os.close(fd)
                except OSError:
                    pass
                setattr(self, name, -1)

    def stop(self, *, kill: bool = False) -> None:
        """End the helper and reap it: at once with ``kill``, else after its current job."""
        if not self.alive:
            return
        self.alive = False
        if kill:
            try:
                os.kill(self.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        self._close()  # a helper waiting for a job sees the end of ``jobs`` and leaves
        try:
            os.waitpid(self.pid, 0)
        except ChildProcessError:
            pass


_workers: dict = {}


def get(name: str, serve, *, setup=None) -> Worker:
    """The live helper called ``name`` of this process, started on first use."""
    if not running(name):
        _workers.pop(name, None)
        _workers[name] = Worker(serve, setup=setup)
    return _workers[name]


def running(name: str) -> bool:
    """A helper ``name`` of this process is alive (one that ended since its last job is reaped)."""
    w = _workers.get(name)
    if w is None or not w.alive or w.owner != os.getpid():
        return False
    try:
        pid, _ = os.waitpid(w.pid, os.WNOHANG)
    except ChildProcessError:
        pid = w.pid
    if pid:
        w.alive = False
        w._close()
        return False
    return True


def stop(name: str | None = None, *, kill: bool = False) -> None:
    """Stop one helper (or all), reaping it; the next :func:`get` starts a new one."""
    for key in [name] if name is not None else list(_workers):
        w = _workers.pop(key, None)
        if w is not None and w.owner == os.getpid():
            w.stop(kill=kill)


def _forget_in_child() -> None:
    # The helpers belong to the parent: a forked child must neither use nor stop them, only
    # drop its copies of their pipes, so that they still see the parent's exit.
    for w in _workers.values():
        if w.alive and w.owner != os.getpid():
            w._close()
            w.alive = False
    _workers.clear()


def _at_exit() -> None:
    # Close the pipes and do not wait: each helper sees the end of its jobs and leaves by
    # itself, and the exiting process does not pay for the teardown of a second large one.
    for w in _workers.values():
        if w.owner == os.getpid():
            w._close()
            w.alive = False
    _workers.clear()


atexit.register(_at_exit)
os.register_at_fork(after_in_child=_forget_in_child)
