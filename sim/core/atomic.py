"""Atomic output: folders that are replaced whole, files that are replaced whole.

:func:`atomic_dir` builds an output folder ``DIR`` in a private hidden temporary folder
beside it and swaps it into place in one step, so ``DIR`` is at every instant either the
old complete folder or the new complete one, never missing nor partial, whatever happens
to the writer (an exception, Ctrl-C, ``SIGKILL``, a second writer of the same ``DIR``).

The commit, step by step (each step is a named :func:`~sim.core.lifecycle.fault_point`
that the fault-injection tests kill the writer at):

1. a lock file ``.<DIR>.losim-tmp.<pid>-<random>.lock`` beside ``DIR`` is created and
   ``flock``-ed for the writer's lifetime, then the temporary folder
   ``.<DIR>.losim-tmp.<pid>-<random>`` (same name without ``.lock``) is made, with the
   marker file :data:`MARKER` in it, and the caller writes into it;
2. ``output:tmp-complete``: the temporary folder holds everything;
3. it is exchanged with ``DIR`` by ``renameat2(RENAME_EXCHANGE)`` (Linux >= 3.15; a plain
   ``rename`` when ``DIR`` does not exist yet, with ``RENAME_NOREPLACE`` so a ``DIR``
   created meanwhile by another writer is exchanged instead of clobbered);
   ``output:swapped``: ``DIR`` is the new folder, the temporary name holds the old one;
4. the old folder is removed; ``output:cleaned``; the lock file is removed.

Two writers of one ``DIR`` both succeed: the last exchange wins, each folder complete.
Where ``renameat2`` is missing (not Linux, or a file system without it) the swap falls
back to two renames (``DIR`` to ``<tmp>.old``, ``<tmp>`` to ``DIR``), with a short window
in which ``DIR`` is missing.

A write that does not fit (``ENOSPC``, ``EDQUOT``, ``EFBIG``, ``EROFS``: :data:`DISK_FULL`) removes the
temporary folder like any error and is raised again as an ``OSError`` naming ``DIR``.

Leftovers of killed writers (temporary folders, old folders, lock files) are removed by the
next :func:`atomic_dir` of the same ``DIR``: only those whose lock can be taken, so a live
writer's temporary folder is never touched.

:func:`atomic_write_bytes` replaces one file the same way
(a temporary file beside it, then ``os.replace``), for outputs that are updated file by
file inside a folder that is not swapped whole (a sweep's report).
"""

from __future__ import annotations

import ctypes
import errno
import fcntl
import os
import platform
import secrets
import shutil
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from models.base.filename import file_name
from sim.core.lifecycle import fault_point
from sim.core.outdir import MARKER, TMP_TAG, check_replaceable, marker_text
from sim.core.outpath import DISK_FULL  # re-exported: the one definition is there

__all__ = [
    "DISK_FULL",
    "MARKER",
    "TMP_TAG",
    "atomic_dir",
    "atomic_write_bytes",
    "clean_leftovers",
    "exchange",
    "short_stem",
]


_AT_FDCWD = -100
_RENAME_NOREPLACE = 1
_RENAME_EXCHANGE = 2
# renameat2's syscall number where libc has no wrapper (glibc < 2.28)
_SYS_RENAMEAT2 = {"x86_64": 316, "aarch64": 276, "riscv64": 276, "i686": 353, "i386": 353, "armv7l": 382}


class _NoRenameat2(OSError):
    """``renameat2`` or the requested flag is not available here."""


def _renameat2_fn():
    if not sys.platform.startswith("linux"):
        return None
    try:
        libc = ctypes.CDLL(None, use_errno=True)
    except OSError:  # pragma: no cover
        return None
    fn = getattr(libc, "renameat2", None)
    if fn is not None:
        fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
        fn.restype = ctypes.c_int
        return fn
    nr = _SYS_RENAMEAT2.get(platform.machine())  # pragma: no cover - old glibc only
    if nr is None or not hasattr(libc, "syscall"):  # pragma: no cover
        return None
    sc = libc.syscall  # pragma: no cover

    def fn(olddirfd, old, newdirfd, new, flags):  # pragma: no cover
        return sc(ctypes.c_long(nr), olddirfd, old, newdirfd, new, ctypes.c_uint(flags))

    return fn  # pragma: no cover


_RENAMEAT2 = _renameat2_fn()


def _rename2(src: Path, dst: Path, flags: int) -> None:
    """``renameat2(src, dst, flags)``; :class:`_NoRenameat2` where it is not supported."""
    if _RENAMEAT2 is None:
        raise _NoRenameat2(errno.ENOSYS, "renameat2 is not available")
    rc = _RENAMEAT2(_AT_FDCWD, os.fsencode(src), _AT_FDCWD, os.fsencode(dst), flags)
    if rc != 0:
        err = ctypes.get_errno()
        if err in (errno.ENOSYS, errno.EINVAL):  # no syscall, or the file system lacks the flag
            raise _NoRenameat2(err, os.strerror(err), str(dst))
        raise OSError(err, os.strerror(err), str(src), None, str(dst))


def exchange(new: Path, target: Path) -> Path | None:
    """Put the folder ``new`` at ``target`` in one step.

    Returns
    -------
    Path or None
        Where the previous ``target`` now is (``new``'s old name, or ``new`` + ``.old`` in
        the two-rename fallback), to be removed by the caller; None if there was none.
    """
    for _ in range(1000):  # another writer may create or replace target in between
        try:
            try:
                _rename2(new, target, _RENAME_NOREPLACE)
                return None
            except FileExistsError:
                pass
            try:
                _rename2(new, target, _RENAME_EXCHANGE)
                return new
            except FileNotFoundError:  # target vanished since: try a plain rename again
                continue
        except _NoRenameat2:
            return _exchange_two_renames(new, target)
    raise OSError(errno.EBUSY, "could not put the output folder in place (it keeps changing)", str(target))


def _exchange_two_renames(new: Path, target: Path) -> Path | None:
    """The fallback of :func:`exchange`: ``target`` is missing for a moment."""
    aside = new.with_name(new.name + ".old")
    moved = None
    for _ in range(1000):
        try:
            os.rename(target, aside)
            moved = aside
        except FileNotFoundError:
            pass
        try:
            os.rename(new, target)
            return moved
        except OSError as exc:
            if exc.errno not in (errno.EEXIST, errno.ENOTEMPTY):
                raise
            if moved is not None:  # another writer put a folder there meanwhile: ours replaces it
                shutil.rmtree(aside, ignore_errors=True)
                moved = None
    raise OSError(errno.EBUSY, "could not put the output folder in place (it keeps changing)", str(target))


def short_stem(name: str, limit: int = 60) -> str:
    """``name``, or for a long one its start and a hash, short enough for the hidden
    temporary names beside a folder called ``name`` (file names are at most 255 bytes;
    :func:`models.base.filename.file_name`)."""
    return file_name(name, limit)


def _prefix(target: Path) -> str:
    return f".{short_stem(target.name)}{TMP_TAG}"


def _remove(path: Path) -> None:
    if path.is_symlink() or (path.exists() and not path.is_dir()):
        path.unlink(missing_ok=True)
    else:
        shutil.rmtree(path, ignore_errors=True)


def _same_file(path: Path, fd: int) -> bool:
    try:
        st = os.stat(path)
    except FileNotFoundError:
        return False
    fs = os.fstat(fd)
    return (st.st_dev, st.st_ino) == (fs.st_dev, fs.st_ino)


def clean_leftovers(target: Path) -> list[Path]:
    """Remove the hidden leftovers of dead writers of ``target``; return what was removed.

    A temporary entry belongs to a dead writer when its lock file can be locked (a live
    writer holds its lock for as long as it runs), or when it has no lock file at all (a
    writer or cleaner was killed while removing it).
    """
    target = Path(target)
    prefix = _prefix(target)
    try:
        names = [n for n in os.listdir(target.parent) if n.startswith(prefix)]
    except FileNotFoundError:
        return []
    tokens = sorted({n.removesuffix(".lock").removesuffix(".old") for n in names})
    removed: list[Path] = []
    for token in tokens:
        base = target.parent / token
        lock = base.with_name(token + ".lock")
        try:
            fd = os.open(lock, os.O_RDWR | os.O_NOFOLLOW)
        except FileNotFoundError:
            fd = None
        except OSError:
            continue
        try:
            if fd is not None:
                try:
                    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                except BlockingIOError:
                    continue  # a live writer
                if not _same_file(lock, fd):
                    continue  # another cleaner was here first
            for p in (base, base.with_name(token + ".old")):
                if p.exists() or p.is_symlink():
                    _remove(p)
                    removed.append(p)
            if fd is not None:
                lock.unlink(missing_ok=True)
                removed.append(lock)
        finally:
            if fd is not None:
                os.close(fd)
    return removed


def _take_lock(parent: Path, prefix: str) -> tuple[int, Path]:
    """Create and lock a fresh lock file; return its descriptor and the temporary name."""
    for _ in range(100):
        token = f"{prefix}{os.getpid()}-{secrets.token_hex(4)}"
        lock = parent / f"{token}.lock"
        try:
            fd = os.open(lock, os.O_RDWR | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, 0o644)
        except FileExistsError:
            continue
        fcntl.flock(fd, fcntl.LOCK_EX)  # waits only while a cleaner looks at it
        if _same_file(lock, fd):
            return fd, parent / token
        os.close(fd)  # a cleaner took it for a dead writer's between our open and flock
    raise OSError(errno.EEXIST, "could not create a lock file", str(parent))


def _release(fd: int, lock: Path) -> None:
    try:
        lock.unlink(missing_ok=True)
    finally:
        os.close(fd)


@contextmanager
def atomic_dir(target: str | Path, command: str) -> Iterator[Path]:
    """Yield a fresh temporary folder beside ``target``; on success it replaces ``target``.

    ``target``'s own symbolic link, if it is one, is followed (the folder it points to is
    replaced).  The marker file :data:`~sim.core.outdir.MARKER`, naming ``command`` (the
    losim command writing, one of :data:`~sim.core.outdir.COMMANDS`), is written into the
    folder first.  A ``target`` that :func:`~sim.core.outdir.check_replaceable` refuses for
    ``command`` (another command's folder, a folder losim did not write) raises its
    :class:`~models.base.errors.ScenarioError`, at entry and again just before the swap.  On an
    exception the temporary folder is removed and ``target`` is left as it was; after a
    ``SIGKILL`` the next :func:`atomic_dir` of ``target`` removes what was left (see the
    module docstring for the steps and their fault points).
    """
    text = marker_text(command)
    check_replaceable(target, command)
    target = Path(os.path.realpath(target))
    parent = target.parent
    parent.mkdir(parents=True, exist_ok=True)
    clean_leftovers(target)
    fd, tmp = _take_lock(parent, _prefix(target))
    lock = tmp.with_name(tmp.name + ".lock")
    swapped = False
    try:
        tmp.mkdir()
        (tmp / MARKER).write_text(text, encoding="utf-8")
        yield tmp
        fault_point("output:tmp-complete")
        check_replaceable(target, command)  # again: something may have appeared there meanwhile
        old = exchange(tmp, target)
        swapped = True
        fault_point("output:swapped")
        if old is not None:
            _remove(old)
        fault_point("output:cleaned")
    except BaseException as exc:
        if not swapped:
            _remove(tmp)
        if isinstance(exc, OSError) and exc.errno in DISK_FULL and not swapped:
            # the output did not fit (a disk filled meanwhile): name the folder, not the temporary file
            raise OSError(exc.errno, os.strerror(exc.errno), str(target)) from exc
        raise
    finally:
        _release(fd, lock)


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Replace the file ``path`` with ``data`` in one step (a locked temporary file beside
    it, synced, then renamed onto it); leftovers of killed writers of ``path`` are removed
    first, as by :func:`atomic_dir`."""
    path = Path(path)
    clean_leftovers(path)
    fd, tmp = _take_lock(path.parent, _prefix(path))
    lock = tmp.with_name(tmp.name + ".lock")
    try:
        with open(tmp, "xb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    finally:
        _release(fd, lock)
    return path
