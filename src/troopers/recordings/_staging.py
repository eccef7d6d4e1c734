"""A recording's file, written like a run folder: under a temporary name beside its target.

A :class:`StagedFile` is ``.NAME.XXXXXXXX.tmp`` in the target's folder (made, with its parents,
when missing) while the run goes on; :meth:`StagedFile.commit` renames it over the target once the
recording is complete. An interrupted or failed recording is removed by :meth:`StagedFile.discard`
(or, when nobody calls it, when the object is dropped or the interpreter exits), so an earlier
file at the target is never touched and no half file is left (a process killed with SIGKILL leaves
only its ``.tmp`` file, never a damaged target).
"""

from __future__ import annotations

import os
import tempfile
import weakref
from pathlib import Path
from typing import IO, NoReturn

from .._files import missing_folders, remove_empty, usual_mode
from ..errors import ScenarioError

__all__ = ["StagedFile", "StagedSink", "check_target", "write_error"]


def write_error(target: Path, exc: OSError | str) -> ScenarioError:
    """The one-line error of a recording that could not be written to ``target``."""
    reason = exc if isinstance(exc, str) else (exc.strerror or str(exc))
    return ScenarioError(f"cannot write to {target}: {reason}")


def check_target(path: str | Path) -> Path:
    """``path`` as a :class:`~pathlib.Path`, after checking that a recording can be written there:
    not a folder nor a special file, and its nearest existing folder writable (the missing ones are
    made when the recording starts). Raises :class:`~troopers.errors.ScenarioError` naming it."""
    path = Path(path)
    try:
        if path.name in ("", ".", "..") or path.is_dir():
            raise write_error(path, "it is a folder")
        if path.exists() and not path.is_file():
            raise write_error(path, "it exists and is not a regular file")
        base = path.parent
        while not base.exists() and base != base.parent:
            base = base.parent
        if not base.is_dir():
            raise write_error(path, f"{base} is not a folder")
        if not os.access(base, os.W_OK | os.X_OK):
            raise write_error(path, f"{base} is not a writable folder")
    except OSError as exc:  # a folder on the way that cannot be looked into
        raise write_error(path, exc) from None
    return path


def _remove(fh: IO[bytes] | None, temp: str, made: list[Path]) -> None:
    """Remove the temporary file (first, so that closing it writes nothing that is kept) and the
    folders made for it, when they are still empty."""
    try:
        Path(temp).unlink(missing_ok=True)
    except OSError:
        pass
    if fh is not None:
        try:
            fh.close()
        except OSError:
            pass
    remove_empty(made)


class StagedFile:
    """A binary file written under a temporary name beside ``target`` and renamed over it at
    :meth:`commit`; a file-like object (``write``, ``tell``, ``flush``) for writers such as
    ``mcap.writer.Writer``.

    Every ``OSError`` while writing (a full disk, a quota, a file-size limit) removes the
    temporary file and raises :class:`~troopers.errors.ScenarioError` naming ``target`` and the
    reason. With ``open_file=False`` the temporary file is only made, for a writer that opens
    :attr:`temp` itself (Rerun's file sink).
    """

    def __init__(self, target: str | Path, open_file: bool = True) -> None:
        self.target = check_target(target)
        made = missing_folders(self.target.parent)  # those this recording makes
        try:
            self.target.parent.mkdir(parents=True, exist_ok=True)
            fd, temp = tempfile.mkstemp(prefix=f".{self.target.name}.", suffix=".tmp", dir=self.target.parent)
        except OSError as exc:
            _remove(None, "", made)
            raise write_error(self.target, exc) from None
        self.temp = Path(temp)
        if open_file:
            self._fh: IO[bytes] | None = os.fdopen(fd, "wb")
        else:
            os.close(fd)
            self._fh = None
        self._cleanup = weakref.finalize(self, _remove, self._fh, temp, made)
        self.committed = False

    @property
    def pending(self) -> bool:
        """Whether the temporary file is still there (neither committed nor discarded)."""
        return self._cleanup.alive

    def _fail(self, exc: OSError) -> NoReturn:
        self.discard()
        raise write_error(self.target, exc) from None

    def _file(self) -> IO[bytes]:
        if self._fh is None or not self.pending:
            raise ValueError(f"{self.target}: the recording's file is no longer open")
        return self._fh

    def write(self, data: bytes) -> int:
        try:
            return self._file().write(data)
        except OSError as exc:
            self._fail(exc)

    def tell(self) -> int:
        try:
            return self._file().tell()
        except OSError as exc:
            self._fail(exc)

    def flush(self) -> None:
        try:
            self._file().flush()
        except OSError as exc:
            self._fail(exc)

    def close(self) -> None:
        """Write out what is buffered and close the temporary file (it stays until :meth:`commit`)."""
        if self._fh is not None and not self._fh.closed:
            try:
                self._fh.close()
            except OSError as exc:
                self._fail(exc)

    def commit(self) -> Path:
        """Close the temporary file and rename it over the target, with a plain file's mode; returns the target."""
        if not self.pending:
            raise ValueError(f"{self.target}: the recording was discarded; nothing to commit")
        self.close()
        try:
            usual_mode(self.temp)
            os.replace(self.temp, self.target)
        except OSError as exc:
            self._fail(exc)
        self._cleanup.detach()
        self.committed = True
        return self.target

    def discard(self) -> None:
        """Remove the temporary file (and the folders made for it, if empty); the target is left as it was."""
        self._cleanup()


class StagedSink:
    """What a sink writing a :class:`StagedFile` (its ``_file``) gives :class:`~troopers.recordings.RunRecorder`."""

    _file: StagedFile

    @property
    def temp(self) -> Path:
        """The temporary file written until :meth:`commit`."""
        return self._file.temp

    def commit(self) -> Path:
        """Rename the finished file (after ``close``) over the target; returns the target."""
        return self._file.commit()

    def discard(self) -> None:
        """Remove the temporary file, finished or not; a file at the target is left as it was."""
        self._file.discard()
