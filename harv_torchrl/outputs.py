"""Where the project writes: output directories checked before any work, every report or run
file written atomically, run directories locked.

- :func:`check_output_dir` (and :func:`check_output_file` for a single-file ``--out``): the
  directory can be created and a file written in it, or an :class:`OutputError` naming the
  option and the path, before a command flies, trains or allocates anything.
- :func:`write_atomic`: a temporary file in the same directory (``.<name>.tmp<pid>``, opened
  with ``O_EXCL | O_NOFOLLOW``), fsync'ed, then ``os.replace``'d over the target, so a crash
  leaves the previous file whole. A target that is a symbolic link is refused: the project never
  creates one, so a link in an output directory was planted, and writing through it would
  overwrite a file outside that directory.
- :func:`refuse_links`: the same refusal for every file a command will write, checked up front.
- :class:`DirLock`: an exclusive ``fcntl.flock`` on ``<dir>/.lock``, held while a run writes
  into the directory; a second writer is refused. Re-entrant within one process.
- :func:`warn`: one line on stderr (``harv_torchrl: warning: ...``), for inputs that are
  recomputed or ignored rather than refused.

:class:`OutputError` is a ``ValueError``: ``harv`` and ``train.py`` print it as one line and
exit with code 2.
"""

from __future__ import annotations

import io
import os
import sys
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import BinaryIO

Payload = str | bytes | Callable[[BinaryIO], None]
_NOFOLLOW = getattr(os, "O_NOFOLLOW", 0)


class OutputError(ValueError):
    """An output path that cannot be created, written or locked, or a planted link."""


def warn(message: str) -> None:
    """One line on stderr: ``harv_torchrl: warning: <message>``."""
    print(f"harv_torchrl: warning: {message}", file=sys.stderr)


def _why(err: OSError) -> str:
    return err.strerror or type(err).__name__


def check_output_dir(path: str | Path, option: str = "--out", *, create: bool = True) -> Path:
    """Create ``path`` (parents included) and check a file can be written in it; returns it.
    With ``create=False`` nothing is made: the nearest existing ancestor must be a writable
    directory (for a command that checks its other inputs before it makes its directory).

    Raises :class:`OutputError` naming ``option`` and the path: it is a file, it sits under a
    file, it cannot be created (``/proc/x``) or it is not writable."""
    p = Path(path).expanduser()
    if p.exists() and not p.is_dir():
        raise OutputError(f"{option} {str(p)!r} is a file, not a directory")
    where = p
    if not create:
        while not where.exists() and where != where.parent:
            where = where.parent
        if not where.is_dir():
            raise OutputError(
                f"{option} {str(p)!r} cannot be created: {str(where)!r} is a file, not a "
                "directory; give a writable directory"
            )
    else:
        try:
            p.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise OutputError(
                f"{option} {str(p)!r} cannot be created: {_why(err)}; give a writable directory"
            ) from None
    probe = where / f".harv-write-test{os.getpid()}"
    try:
        fd = os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL | _NOFOLLOW, 0o600)
        os.close(fd)
        os.unlink(probe)
    except OSError as err:
        raise OutputError(
            f"{option} {str(p)!r} is not writable ({str(where)!r}: {_why(err)}); give a "
            "writable directory"
        ) from None
    return p


def check_output_file(path: str | Path, option: str = "--out", *, create: bool = True) -> Path:
    """A single output file: not a directory, not a link, its directory writable (created
    unless ``create`` is false, when a missing one is the error)."""
    p = Path(path).expanduser()
    if p.is_dir():
        raise OutputError(f"{option} {str(p)!r} is a directory; give a file path")
    if not create and not p.parent.is_dir():
        raise OutputError(f"{option} {str(p)!r}: directory {str(p.parent)!r} does not exist")
    check_output_dir(p.parent, f"{option} {str(p)!r}: directory")
    refuse_links([p])
    return p


def refuse_links(paths: Iterable[str | Path]) -> None:
    """Raise :class:`OutputError` for the first of ``paths`` that is a symbolic link."""
    for p in paths:
        p = Path(p)
        if p.is_symlink():
            raise OutputError(
                f"refusing to write {str(p)!r}: it is a symbolic link (to "
                f"{os.readlink(p)!r}) that this project did not create; remove it or use "
                "another output directory"
            )


def refuse_links_in(directory: str | Path, suffixes: tuple[str, ...]) -> None:
    """:func:`refuse_links` for every entry of ``directory`` ending in one of ``suffixes`` (the
    report files a command rewrites)."""
    d = Path(directory)
    if d.is_dir():
        refuse_links(sorted(p for p in d.iterdir() if p.name.endswith(suffixes)))


def write_atomic(path: str | Path, data: Payload) -> Path:
    """Write ``data`` (text, bytes, or ``fn(binary_file)``) to ``path`` through a same-directory
    temporary file and ``os.replace``; a symbolic link at ``path`` is refused (module
    docstring). Returns ``path``."""
    path = Path(path)
    refuse_links([path])
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    if tmp.is_symlink() or tmp.exists():
        tmp.unlink()  # our own leftover, or a planted name: unlinking a link never follows it
    try:
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | _NOFOLLOW, 0o666)
    except OSError as err:
        raise OutputError(f"cannot write {str(path)!r}: {_why(err)}") from None
    try:
        with os.fdopen(fd, "wb") as fh:
            if callable(data):
                data(fh)
            else:
                fh.write(data.encode() if isinstance(data, str) else data)
            fh.flush()
            os.fsync(fh.fileno())
        refuse_links([path])
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


def text_writer(fn: Callable[[io.TextIOWrapper], None]) -> Callable[[BinaryIO], None]:
    """Adapt ``fn(text_file)`` (e.g. a ``csv.writer`` user) to :func:`write_atomic`."""

    def write(fh: BinaryIO) -> None:
        text = io.TextIOWrapper(fh, encoding="utf-8", newline="")
        fn(text)
        text.flush()
        text.detach()

    return write


class DirLock:
    """Exclusive lock of a directory in use (``<dir>/.lock``, ``fcntl.flock``): ``acquire()``
    raises :class:`OutputError` while another process holds it; re-entrant in one process.
    Released by :meth:`release` or at process exit."""

    _held: dict[str, list] = {}  # real path -> [fd, count]

    def __init__(self, directory: str | Path, what: str = "directory") -> None:
        self.directory = Path(directory)
        self.what = what
        self._key = os.path.realpath(self.directory)

    def acquire(self) -> DirLock:
        import fcntl

        held = self._held.get(self._key)
        if held is not None:
            held[1] += 1
            return self
        path = self.directory / ".lock"
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT | _NOFOLLOW, 0o644)
        except OSError as err:
            where = f"{self.what} {str(self.directory)!r}"
            raise OutputError(f"cannot lock {where}: {_why(err)}") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            raise OutputError(
                f"{self.what} {str(self.directory)!r} is in use by another process (it holds "
                f"{str(path)!r}); wait for it to finish or choose another directory"
            ) from None
        self._held[self._key] = [fd, 1]
        return self

    def release(self) -> None:
        held = self._held.get(self._key)
        if held is None:
            return
        held[1] -= 1
        if held[1] == 0:
            os.close(held[0])  # closing the descriptor drops the flock
            del self._held[self._key]

    def __enter__(self) -> DirLock:
        return self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()


__all__ = [
    "DirLock",
    "OutputError",
    "check_output_dir",
    "check_output_file",
    "refuse_links",
    "refuse_links_in",
    "text_writer",
    "warn",
    "write_atomic",
]
