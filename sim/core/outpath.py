"""Whether an output path can be written at all, found before any work.

:func:`path_problem` walks the path the way the kernel does, one component at a time
(``os.stat`` of each prefix), so what the final ``mkdir`` or ``rename`` would fail on is
found up front: a symbolic-link loop (``ELOOP``), a symbolic link to nothing, a component
that is a file (``ENOTDIR``), a name too long for the file system (``ENAMETOOLONG``), a
folder that cannot be looked into (``EACCES``).  :func:`probe_writable` then writes for
real: it creates a hidden folder and a file in it, in the folder where the output (or its
temporary folder) will be created, and removes both: ``os.access`` is no test for root, nor
for a read-only file system or a pseudo file system such as ``/proc``.

Both return a reason (one short phrase) or ``None``; :mod:`sim.core.outdir` turns a reason
into the command's one-line refusal.  :data:`DISK_FULL` is what a write that was possible up
front may still fail with (defined here, a module of the standard library only, for
:mod:`sim.core.atomic` and the command line's :mod:`sim.cli_contract` alike).
"""

from __future__ import annotations

import errno
import os
import secrets
import stat
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

__all__ = ["DISK_FULL", "PROBE_TAG", "path_problem", "probe_writable", "os_reason", "prefixes", "disk_full_names"]

#: The errors of a write that the file system refused while the command ran: no space, no
#: quota left, a file-size limit, a file system that became read-only.
DISK_FULL = (errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EROFS)

#: Tag in the name of the short-lived probe folder (removed at once).
PROBE_TAG = ".losim-probe."

_REASONS = {
    errno.ELOOP: "is a loop of symbolic links",
    errno.ENAMETOOLONG: "is a name longer than the file system allows",
    errno.EACCES: "cannot be looked into (permission denied)",
    errno.EPERM: "cannot be written (operation not permitted)",
    errno.EROFS: "is on a read-only file system",
    errno.ENOSPC: "is on a file system with no space left",
    errno.EDQUOT: "is on a file system where your disk quota is used up",
    errno.ENOENT: "is not a folder where files can be created",
    errno.ENOTDIR: "is not a folder",
}


def os_reason(exc: OSError) -> str:
    """A short phrase for an ``OSError`` met on a path (``"is on a read-only file system"``)."""
    return _REASONS.get(exc.errno or 0, f"cannot be used ({exc.strerror or exc})")


def prefixes(path: str | Path) -> list[Path]:
    """The prefixes of ``path`` made absolute (not normalised: ``..`` stays a component, as
    the kernel reads it), shortest first, ``path`` itself last."""
    p = Path(path).absolute()
    return [*reversed(p.parents), p]


def path_problem(path: str | Path) -> str | None:
    """Why ``path`` (an output folder, existing or not) cannot be reached, or ``None``.

    Each prefix is ``stat``-ed, shortest first: the first one that does not exist ends the
    walk (the rest will be created), unless it is a symbolic link (to nothing: ``mkdir``
    would fail on it).  Every existing prefix but ``path`` itself must be a folder.

    Returns
    -------
    str or None
        ``"PREFIX REASON"``, for instance ``"/tmp/a is a loop of symbolic links"``.
    """
    parts = prefixes(path)
    for i, a in enumerate(parts):
        try:
            st = os.stat(a)
        except OSError as exc:
            if exc.errno == errno.ENOENT:
                if os.path.islink(a):
                    return f"{a} is a symbolic link to {os.readlink(a)}, which does not exist"
                return None
            if exc.errno == errno.ENOTDIR and i > 0:
                return f"{parts[i - 1]} is a file, not a folder"
            return f"{a} {os_reason(exc)}"
        if i < len(parts) - 1 and not stat.S_ISDIR(st.st_mode):
            return f"{a} is a file, not a folder"
    return None


def probe_writable(folder: str | Path) -> str | None:
    """Create a hidden folder with a file in it inside ``folder``, then remove both; return
    why that failed (``"/proc cannot ..."``), or ``None``."""
    folder = Path(folder)
    probe = folder / f"{PROBE_TAG}{os.getpid()}-{secrets.token_hex(4)}"
    try:
        os.mkdir(probe, 0o700)
    except OSError as exc:
        return f"{folder} {os_reason(exc)}"
    try:
        fd = os.open(probe / "f", os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, 0o600)
        os.close(fd)
        os.unlink(probe / "f")
    except OSError as exc:
        return f"{folder} {os_reason(exc)}"
    finally:
        try:
            os.rmdir(probe)
        except OSError:  # pragma: no cover - the file could not be removed either
            pass
    return None


@contextmanager
def disk_full_names(out: str | Path) -> Iterator[None]:
    """A write that does not fit (:data:`DISK_FULL`) while the work for the output folder
    ``out`` goes is reported against ``out``: the recording is written as the runs go into a
    temporary file (``sim.output.recording_stream.temp_recording``, in ``$TMPDIR``) before it
    is placed in the folder, and a message naming that file would not say which output
    failed."""
    try:
        yield
    except OSError as exc:
        if exc.errno in DISK_FULL and not str(exc.filename or "").startswith(str(out)):
            raise OSError(exc.errno, exc.strerror, str(out)) from exc
        raise
