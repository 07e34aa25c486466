"""Writing outputs safely: exclusive locks, atomic replacement, clear errors on a full disk.

Every output of ``validation`` (stability run files, study folders, reference builds) goes
through this module:

* :func:`exclusive` — an exclusive ``fcntl.flock`` on a sidecar lock file (``RUN.h5.lock``, or
  ``DIR/.lock`` for a folder) held for the whole run.  The lock file holds the holder's pid; it is
  never deleted (deleting a held lock file would let a third writer lock a new inode).  A stale
  lock file of a dead process is harmless: the kernel drops a flock when its holder dies.  A
  second writer gets :class:`Locked`, naming the holder's pid; the first keeps running untouched.
* :func:`write_bytes` / :func:`write_text` — the whole content is built in memory first (HDF5
  through ``io.BytesIO``, plots through ``savefig`` into a buffer), then written to a unique
  temporary file in the target's folder (``tempfile.mkstemp``: ``.NAME.XXXX.tmp``), flushed and
  fsynced, and moved over the target with ``os.replace``.  A kill or a full disk at any point
  leaves the previous file as it was (and at worst a temporary file that :func:`remove_stale_temps`
  deletes under the lock at the next run).  Building HDF5 files in memory also keeps a full disk
  away from the HDF5 library, which does not always survive a failing write (a segfault).
* :func:`append_line` — append-only records (``tasks.jsonl``): a line torn by a kill is
  terminated before the next record is appended, so it never costs the next record.

Failures come back as :class:`OutputError` with what could not be written, where, and why
("No space left on device" for ENOSPC).  All byte writes go through :func:`_write_all` (the one
place a test injects a fault).
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import glob
import os
import tempfile

#: suffix of the temporary files (``.NAME.<random>.tmp``) and of the lock files
TMP_SUFFIX = ".tmp"
LOCK_NAME = ".lock"


class OutputError(RuntimeError):
    """An output that cannot be written (no space, no permission, not a folder, ...)."""


class Locked(OutputError):
    """The output is held by another running process (its pid is in the message)."""


def _reason(e: OSError) -> str:
    if e.errno == errno.ENOSPC:
        return "no space left on device (ENOSPC)"
    if e.errno == errno.EDQUOT:
        return "disk quota exceeded (EDQUOT)"
    return e.strerror or str(e)


def _write_all(fd: int, data: bytes) -> None:
    """Write every byte of ``data`` to ``fd`` (``os.write`` may write fewer)."""
    view = memoryview(data)
    while view:
        n = os.write(fd, view)
        view = view[n:]


def _fsync_dir(folder) -> None:
    # the rename itself is durable only once the folder is synced; best effort (not on every fs)
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


# -- folders ---------------------------------------------------------------------------------
def ensure_dir(path, arg: str = "--out") -> str:
    """Create the folder ``path`` (with parents) and check it is writable; :class:`OutputError`
    naming ``arg`` otherwise."""
    path = os.fspath(path)
    try:
        os.makedirs(path, exist_ok=True)
    except FileExistsError:
        raise OutputError(f"{arg} {path!r}: not a folder (a file of that name exists)") from None
    except OSError as e:
        raise OutputError(f"{arg} {path!r}: cannot create the folder: {_reason(e)}") from None
    if not os.path.isdir(path):
        raise OutputError(f"{arg} {path!r}: not a folder")
    if not os.access(path, os.W_OK | os.X_OK):
        raise OutputError(f"{arg} {path!r}: the folder is not writable")
    return path


# -- locks -----------------------------------------------------------------------------------
def lock_path(target) -> str:
    """The lock file of ``target``: ``DIR/.lock`` for a folder, ``FILE.lock`` for a file."""
    target = os.fspath(target)
    return os.path.join(target, LOCK_NAME) if os.path.isdir(target) else target + ".lock"


def _holder(path) -> str:
    try:
        with open(path, encoding="ascii", errors="replace") as f:
            pid = f.read().strip()
    except OSError:
        pid = ""
    return pid or "?"


@contextlib.contextmanager
def exclusive(target, what: str = "output", arg: str = "--out"):
    """Hold an exclusive lock on ``target`` (a file or a folder) for the ``with`` block.

    Raises :class:`Locked` at once (no waiting) when another process holds it, naming that
    process's pid and the lock file.
    """
    lp = lock_path(target)
    try:
        fd = os.open(lp, os.O_RDWR | os.O_CREAT, 0o666)
    except OSError as e:
        raise OutputError(f"{arg} {os.fspath(target)!r}: cannot create the lock file {lp}: {_reason(e)}") from None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise Locked(
                f"{arg} {os.fspath(target)!r}: the {what} is being written by another run (pid {_holder(lp)}, "
                f"lock file {lp}); wait for that run to finish, stop it, or choose another {arg}"
            ) from None
        try:
            os.ftruncate(fd, 0)
            _write_all(fd, f"{os.getpid()}\n".encode())
        except OSError:
            pass  # the pid is information for the second writer; the flock itself is what excludes
        yield lp
    finally:
        os.close(fd)  # closing the descriptor releases the flock


# -- atomic files ----------------------------------------------------------------------------
def _tmp_prefix(path) -> str:
    return f".{os.path.basename(path)}."


def remove_stale_temps(path) -> list:
    """Delete the temporary files left by killed writers of ``path`` (call it under the lock)."""
    path = os.fspath(path)
    folder = os.path.dirname(path) or "."
    pattern = os.path.join(glob.escape(folder), glob.escape(_tmp_prefix(path)) + "*" + TMP_SUFFIX)
    gone = []
    for p in glob.glob(pattern):
        try:
            os.unlink(p)
            gone.append(p)
        except OSError:
            pass
    return gone


def write_bytes(path, data: bytes, *, what: str = "output", check=None, mode: int | None = None) -> str:
    """Replace ``path`` atomically by ``data`` (module docstring); returns ``path``.

    ``check(tmp_path)``, if given, runs on the complete temporary file before it replaces
    anything (e.g. read it back); if it raises, nothing is replaced.  ``mode``: the file's
    permissions (default 0666 masked by the umask, as ``open`` would give; mkstemp makes 0600).
    """
    path = os.fspath(path)
    folder = os.path.dirname(path) or "."
    try:
        fd, tmp = tempfile.mkstemp(prefix=_tmp_prefix(path), suffix=TMP_SUFFIX, dir=folder)
    except OSError as e:
        raise OutputError(f"could not write the {what} {path}: {_reason(e)}") from None
    try:
        try:
            _write_all(fd, data)
            os.fsync(fd)
        finally:
            os.close(fd)
        if check is not None:
            check(tmp)
        if mode is None:
            umask = os.umask(0)
            os.umask(umask)
            mode = 0o666 & ~umask
        os.chmod(tmp, mode)
        os.replace(tmp, path)
    except BaseException as e:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        if isinstance(e, OSError):
            keep = " (the previous file is unchanged)" if os.path.exists(path) else ""
            raise OutputError(f"could not write the {what} {path}: {_reason(e)}{keep}") from None
        raise
    _fsync_dir(folder)
    return path


def write_text(path, text: str, *, what: str = "output") -> str:
    return write_bytes(path, text.encode("utf-8"), what=what)


def h5_bytes(fill) -> bytes:
    """The bytes of an HDF5 file built in memory by ``fill(h5py.File)``."""
    import io

    import h5py

    buf = io.BytesIO()
    with h5py.File(buf, "w") as f:
        fill(f)
    return buf.getvalue()


def append_line(path, line: str, *, what: str = "record") -> None:
    """Append one line (a newline is added) to ``path``, flushed and fsynced.

    If the file does not end with a newline — its last line was torn by a kill in the middle of
    a write — that line is terminated first, so the torn part stays one unparsable line and the
    new record is a line of its own.
    """
    path = os.fspath(path)
    data = line.encode("utf-8") + b"\n"
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_APPEND, 0o666)
    except OSError as e:
        raise OutputError(f"could not append the {what} to {path}: {_reason(e)}") from None
    try:
        size = os.fstat(fd).st_size
        if size and os.pread(fd, 1, size - 1) != b"\n":
            data = b"\n" + data
        _write_all(fd, data)
        os.fsync(fd)
    except OSError as e:
        raise OutputError(f"could not append the {what} to {path}: {_reason(e)}") from None
    finally:
        os.close(fd)
