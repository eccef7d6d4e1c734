"""Atomic file output: a reader never sees a half-written file; one writer per output folder."""

from __future__ import annotations

import fcntl
import os
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Iterable, Iterator

from .errors import ScenarioError

__all__ = ["atomic_write_text", "atomic_write_bytes", "usual_mode", "output_lock", "missing_folders", "remove_empty"]


_UMASK = os.umask(0o022)  # read once, at import: os.umask can only be read by setting it
os.umask(_UMASK)


def usual_mode(path: str | Path) -> None:
    """Give a file made by :func:`tempfile.mkstemp` (mode 0600) the mode of a plain ``open``."""
    os.chmod(path, 0o666 & ~_UMASK)


def atomic_write_bytes(path: str | Path, data: bytes | Iterable[bytes]) -> None:
    """Write ``data`` (bytes, or chunks of bytes written one by one, so that a large file is
    never whole in memory) to a temporary file beside ``path``, then rename it over ``path``."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            for chunk in (data,) if isinstance(data, bytes) else data:
                fh.write(chunk)
        usual_mode(tmp)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def atomic_write_text(path: str | Path, text: str | Iterable[str]) -> None:
    """Text version of :func:`atomic_write_bytes` (UTF-8)."""
    atomic_write_bytes(path, text.encode("utf-8") if isinstance(text, str) else (t.encode("utf-8") for t in text))


@contextmanager
def output_lock(out: str | Path) -> Iterator[None]:
    """Hold the output folder ``out`` for this process: a second troopers process that wants to
    write into it (two sweeps, a sweep and its ``--resume``, two runs) is refused with
    :class:`~troopers.errors.ScenarioError` instead of mixing its rows with ours. The lock is a
    file beside the folder (``.NAME.troopers-lock``), removed when released; the operating system
    releases it if the process dies."""
    out = Path(out).resolve()
    path = out.parent / f".{out.name}.troopers-lock"
    made = missing_folders(out.parent)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        fh = open(path, "a+", encoding="utf-8")
    except OSError as exc:
        remove_empty(made)
        raise ScenarioError(f"cannot write to {out}: {exc.strerror or exc}") from None
    try:
        fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        fh.seek(0)
        holder = fh.read().strip() or "?"
        fh.close()
        raise ScenarioError(f"{out}: another troopers process (pid {holder}) is writing into it; "
                            "wait for it to finish or choose another --out") from None
    try:
        fh.seek(0)
        fh.truncate()
        fh.write(str(os.getpid()))
        fh.flush()
        yield
    finally:
        path.unlink(missing_ok=True)
        fh.close()
        remove_empty(made)


def missing_folders(folder: Path) -> list[Path]:
    """``folder`` and its ancestors that do not exist yet, the deepest first: what making it makes."""
    return [f for f in (folder, *folder.parents) if not f.exists()]


def remove_empty(folders: list[Path]) -> None:
    """Remove ``folders`` (deepest first) that this process made, up to the first one that is not
    empty: a refused or failed command leaves no empty folder behind."""
    for folder in folders:
        try:
            folder.rmdir()
        except OSError:
            break
