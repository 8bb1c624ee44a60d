"""Atomic file output: each file is written beside its target and moved into place whole.

:func:`check_target` says, before any work, whether a file can be written at a path: a
name (not empty, not a folder, the expected extension) in an existing folder that takes
a new file. While a file is written it has, where the system allows (Linux ``O_TMPFILE``),
no name at all: the writer gets ``/proc/self/fd/N``, and a process killed even by
SIGKILL leaves nothing behind. Elsewhere it is a hidden ``.name.XXXX.suffix`` beside the
target, removed on any error and on SIGTERM, SIGINT or SIGHUP (which then take their
usual effect). A failed or interrupted write leaves the old file, if any, untouched;
:func:`write_all_atomically` moves several files into place only once all are written.
Failures are one-line :class:`raster.SceneError` messages naming the path.
"""

from __future__ import annotations

import errno
import os
import secrets
import signal
import tempfile
from contextlib import contextmanager
from pathlib import Path

from .errors import SceneError

_SIGNALS = tuple(getattr(signal, name) for name in ("SIGTERM", "SIGINT", "SIGHUP") if hasattr(signal, name))


def check_target(path, extension: str | None = None) -> Path:
    """``path`` as a Path, once it is known that a file can be written there: a file name
    (ending in ``extension`` when given, any case) that is not a folder, in an existing
    folder where a new file can be created (tried with a temporary file)."""
    if not isinstance(path, (str, os.PathLike)) or not os.fspath(path):
        raise SceneError(f"output path: expected a file name, got {path!r}")
    path = Path(path)
    wanted = f" ending in {extension}" if extension else ""
    if path.is_dir():
        raise SceneError(f"{path}: is a folder; expected a file name{wanted}")
    if extension and path.suffix.lower() != extension:
        raise SceneError(f"{path}: expected a file name ending in {extension} (the file written is "
                         f"{extension[1:].upper()})")
    folder = path.parent
    if not folder.exists():
        raise SceneError(f"{path}: folder {folder} does not exist")
    if not folder.is_dir():
        raise SceneError(f"{path}: {folder} is not a folder")
    try:
        _Temporary(path, ".probe").discard()
    except OSError as exc:
        raise SceneError(f"{path}: cannot write in folder {folder}: {_reason(exc)}") from None
    return path


def write_atomically(path, write, suffix: str) -> Path:
    """Call ``write(temporary_path)`` and move the result to ``path``; returns the path.

    ``write`` must not rely on the temporary's name (it may be ``/proc/self/fd/N``);
    ``suffix`` ends the name where a named temporary is used. A reader never sees half a
    file, a failed write leaves any old file untouched, and the new file gets the usual
    permissions (0666 less the umask).
    """
    return write_all_atomically([(path, write, suffix)])[0]


def write_all_atomically(jobs) -> list[Path]:
    """Write every ``(path, write, suffix)`` of ``jobs`` as :func:`write_atomically` does,
    moving the files into place only once all of them are written."""
    targets = [check_target(path) for path, _, _ in jobs]
    temporaries = []
    with _signals_unwind():
        try:
            for (_, write, suffix), target in zip(jobs, targets):
                temporaries.append(_Temporary(target, suffix))
                _run(write, temporaries[-1], target)
            for temporary in temporaries:
                _named(temporary)
            for done, temporary in enumerate(temporaries):
                _commit(temporary, targets[:done])
        finally:
            for temporary in temporaries:
                temporary.discard()
    return targets


def _run(write, temporary, target):
    """``write(temporary.path)``, its I/O errors (OSError, and OpenEXR's RuntimeError) as SceneError."""
    try:
        write(temporary.path)
    except (OSError, RuntimeError) as exc:
        raise SceneError(f"{target}: cannot write: {_reason(exc)}; nothing was changed") from None


def _named(temporary):
    try:
        temporary.name_it()
    except OSError as exc:
        raise SceneError(f"{temporary.target}: cannot write: {_reason(exc)}; nothing was changed") from None


def _commit(temporary, written):
    try:
        temporary.commit()
    except OSError as exc:
        kept = f"{', '.join(map(str, written))} written, the rest unchanged" if written else "nothing was changed"
        raise SceneError(f"{temporary.target}: cannot write: {_reason(exc)}; {kept}") from None


def _reason(exc) -> str:
    """The cause of an I/O error in a few words ('No space left on device')."""
    if isinstance(exc, OSError) and exc.strerror:
        return exc.strerror
    text = str(exc).strip().rstrip(".")
    return text.rsplit('". ', 1)[-1] if '". ' in text else text      # OpenEXR: 'Cannot open "f". Why.'


class _Temporary:
    """A file being written beside ``target``: anonymous where the system allows it
    (``path`` is then /proc/self/fd/N), else a hidden named file (``name``)."""

    def __init__(self, target: Path, suffix: str):
        self.target, self.suffix, self.fd, self.name = target, suffix, None, None
        folder = os.fspath(target.parent)
        if hasattr(os, "O_TMPFILE") and os.path.isdir("/proc/self/fd"):
            try:
                self.fd = os.open(folder, os.O_TMPFILE | os.O_WRONLY | os.O_CLOEXEC, 0o666)
                self.path = f"/proc/self/fd/{self.fd}"
                return
            except OSError as exc:
                if exc.errno not in (errno.EOPNOTSUPP, errno.EISDIR, errno.EINVAL):
                    raise
        fd, self.name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=suffix, dir=folder)
        os.close(fd)
        self.path = self.name

    def name_it(self):
        """Give the written file a hidden name beside the target, with the usual permissions."""
        if self.fd is None:
            umask = os.umask(0)
            os.umask(umask)
            os.chmod(self.name, 0o666 & ~umask)
            return
        folder = os.open(self.target.parent, os.O_RDONLY | os.O_DIRECTORY)
        try:
            while self.name is None:
                name = f".{self.target.name}.{secrets.token_hex(4)}{self.suffix}"
                try:        # a directory fd makes this linkat(AT_SYMLINK_FOLLOW): it links the open file
                    os.link(self.path, name, dst_dir_fd=folder, follow_symlinks=True)
                    self.name = os.fspath(self.target.parent / name)
                except FileExistsError:
                    continue
        finally:
            os.close(folder)

    def commit(self):
        os.replace(self.name, self.target)
        self.name = None

    def discard(self):
        """Forget the file (nothing to do once committed)."""
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None
        if self.name is not None:
            try:
                os.unlink(self.name)
            except FileNotFoundError:
                pass
            self.name = None


class _Signalled(BaseException):
    """A termination signal (its number in ``args[0]``) arrived while files were written."""


@contextmanager
def _signals_unwind():
    """While inside: SIGTERM, SIGINT and SIGHUP unwind the stack, so that ``finally``
    blocks remove temporaries, then take their previous effect (in the main thread; an
    ignored signal stays ignored)."""
    def handler(signum, frame):
        raise _Signalled(signum)

    previous = {}
    try:
        for number in _SIGNALS:
            if signal.getsignal(number) is not signal.SIG_IGN:
                previous[number] = signal.signal(number, handler)
    except ValueError:                                   # not the main thread
        pass
    try:
        yield
    except _Signalled as exc:
        _restore(previous)
        previous = {}
        signal.raise_signal(exc.args[0])
        raise SceneError("interrupted while writing; nothing was changed") from None
    finally:
        _restore(previous)


def _restore(previous):
    for number, handler in previous.items():
        signal.signal(number, signal.SIG_DFL if handler is None else handler)
