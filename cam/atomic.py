"""Atomic file output: write to a temporary file beside the target, then rename.

A failed or interrupted write never leaves a partial file at the destination. Used by
``exchange`` (CAD files), ``cli`` (G-code, DXF, SVG, PNG, JSON) and ``machines`` (logs).
"""
from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path
from typing import IO, Iterable, Iterator


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def atomic_path(dest: str | os.PathLike, *, allow_empty: bool = False) -> Iterator[Path]:
    """Yield a temporary path beside ``dest``; rename it onto ``dest`` if the block succeeds.

    The temporary file keeps ``dest``'s suffix, so writers that choose the format by
    extension still work. On any exception the temporary file is removed and ``dest``
    is untouched. A writer that leaves the file empty (OCP writers do when they fail
    quietly) is an error unless ``allow_empty``.
    """
    dest = Path(dest)
    parent = dest.parent if str(dest.parent) else Path(".")
    fd, tmp = tempfile.mkstemp(prefix=f".{dest.stem}.", suffix=f".part{dest.suffix}", dir=parent)
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        if not tmp_path.exists() or (not allow_empty and tmp_path.stat().st_size == 0):
            raise OSError(f"writer produced no data for {dest}")
        # mkstemp creates 0600; give the result the mode a plain open() would have.
        os.chmod(tmp_path, 0o666 & ~_umask())
        os.replace(tmp_path, dest)
    finally:
        if tmp_path.exists():
            tmp_path.unlink()


@contextlib.contextmanager
def atomic_open(dest: str | os.PathLike, mode: str = "w", *, allow_empty: bool = True,
                **kwargs) -> Iterator[IO]:
    """Open a temporary file for writing; rename it onto ``dest`` when the block succeeds."""
    if not any(m in mode for m in "wx"):
        raise ValueError("atomic_open is for writing")
    mode = mode.replace("x", "w")
    with atomic_path(dest, allow_empty=allow_empty) as tmp:
        with open(tmp, mode, **kwargs) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())


def write_lines(dest: str | os.PathLike, lines: Iterable[str]) -> int:
    """Write an iterator of text lines atomically; return the number of lines written.

    If the iterator raises part way, nothing is written at ``dest``.
    """
    n = 0
    with atomic_open(dest, "w", encoding="ascii", newline="\n") as fh:
        for line in lines:
            fh.write(line)
            fh.write("\n")
            n += 1
    return n
