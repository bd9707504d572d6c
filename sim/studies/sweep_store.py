"""The store of a sweep: one line of JSON per point, each point whole or not at all.

Every line is one point's complete result::

    {"format":"losim-sweep-point/1","check":"<16 hex>","point":{...}}

``check`` is the start of the SHA-256 of the ``point`` text, so a line torn by a kill
mid-write, or any other garbage, is recognised and ignored on reading (the point is then
simply not done and runs again).  A line is appended with one ``write`` and ``fsync``;
when the file does not end with a newline (a torn last line) the new line starts with
one, so a torn fragment never glues onto a good record.  The reader keeps the first valid
record of each point.

A store is used by one sweep at a time: :class:`Store` holds an exclusive ``flock`` on it
(released by the kernel when the process dies, even by ``SIGKILL``).  ``--fresh``
rewrites the store without this sweep's points through a temporary file in the same
folder, synced and renamed over the store (the lock moves with it); a temporary file left
by a kill is removed by the next sweep that holds the lock.
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import os
import tempfile
from pathlib import Path

from models.base.errors import ScenarioError
from sim.core.lifecycle import fault_point
from sim.studies.sweep_identity import FORMAT, canonical_json

__all__ = ["DEFAULT_STORE", "Store", "encode", "decode", "read_store", "check_store", "probe_lock"]

#: The store's name in the sweep's folder when the sweep file names no ``store``.
DEFAULT_STORE = "points.jsonl"
_HEAD = b'{"format":"' + FORMAT.encode() + b'","check":"'
_CHECK_LEN = 16


def _check(body: bytes) -> bytes:
    return hashlib.sha256(body).hexdigest()[:_CHECK_LEN].encode()


def encode(point: dict) -> bytes:
    """One store line (with its newline) holding ``point``."""
    body = canonical_json(point).encode()
    return _HEAD + _check(body) + b'","point":' + body + b"}\n"


def decode(line: bytes) -> dict | None:
    """The point of one store line, or None for a torn or garbage line."""
    line = line.rstrip(b"\r\n")
    n = len(_HEAD)
    if not line.startswith(_HEAD) or line[n + _CHECK_LEN : n + _CHECK_LEN + 10] != b'","point":':
        return None
    body = line[n + _CHECK_LEN + 10 : -1]
    if not line.endswith(b"}") or _check(body) != line[n : n + _CHECK_LEN]:
        return None
    try:
        point = json.loads(body)
    except ValueError:
        return None
    return point if isinstance(point, dict) and isinstance(point.get("point_id"), str) else None


def _parse(raw: bytes) -> tuple[dict[str, dict], int]:
    """First valid record per point id, and the number of lines that were not records."""
    out: dict[str, dict] = {}
    bad = 0
    for line in raw.split(b"\n"):
        if not line.strip():
            continue
        point = decode(line)
        if point is None:
            bad += 1
        else:
            out.setdefault(point["point_id"], point)
    return out, bad


def read_store(path: Path) -> dict[str, dict]:
    """Every valid record of a store by point id (no lock taken; a missing store is empty)."""
    try:
        raw = Path(path).read_bytes()
    except FileNotFoundError:
        return {}
    return _parse(raw)[0]


def check_store(path: Path, sweep_file: Path | None = None) -> None:
    """Refuse a ``path`` that exists but is not a sweep store (without touching it)."""
    path = Path(path)
    if not path.exists():
        return
    if not path.is_file():
        raise ScenarioError(sweep_file or path, "store", f"{path} is not a file")
    try:
        with open(path, "rb") as fh:
            start = fh.read(len(_HEAD))
    except OSError as exc:
        raise ScenarioError(sweep_file or path, "store", f"cannot read {path}: {exc.strerror}") from None
    if start and not _HEAD.startswith(start[: len(_HEAD)]):
        raise ScenarioError(
            sweep_file or path,
            "store",
            f"{path} is not a losim sweep store (one JSON record per line, each starting with "
            f"{_HEAD[:30].decode()}...); name another store or move that file away",
        )


def probe_lock(path: Path) -> None:
    """Refuse at once a store that another sweep holds (without creating it)."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except FileNotFoundError:
        return
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        raise ScenarioError(path, "", _IN_USE) from None
    finally:
        os.close(fd)


_IN_USE = "in use by another losim sweep (wait for it to end, or name another store)"


class Store:
    """An open, exclusively locked store (use as a context manager).

    Parameters
    ----------
    path : Path
        The store file; created (with its folder) if missing.
    """

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self._fd = -1

    def __enter__(self) -> Store:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        for _ in range(10):
            fd = os.open(self.path, os.O_RDWR | os.O_APPEND | os.O_CREAT | os.O_CLOEXEC, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                os.close(fd)
                raise ScenarioError(self.path, "", _IN_USE) from None
            try:
                same = os.fstat(fd).st_ino == os.stat(self.path).st_ino
            except FileNotFoundError:
                same = False
            if same:  # else it was replaced (--fresh of another sweep) after we opened it
                self._fd = fd
                break
            os.close(fd)
        else:  # pragma: no cover - replaced ten times in a row
            raise ScenarioError(self.path, "", "keeps being replaced by another process")
        _fsync_dir(self.path.parent)
        for leftover in self.path.parent.glob(f".{self.path.name}.fresh-*"):
            leftover.unlink(missing_ok=True)  # ours is the lock: no live writer owns these
        return self

    def __exit__(self, *exc: object) -> None:
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1

    def _raw(self) -> bytes:
        size = os.fstat(self._fd).st_size
        return os.pread(self._fd, size, 0) if size else b""

    def records(self) -> tuple[dict[str, dict], int]:
        """Valid records by point id, and the number of garbage lines."""
        return _parse(self._raw())

    def append(self, point: dict) -> None:
        """Append one point's record in one write, then ``fsync``."""
        data = encode(point)
        size = os.fstat(self._fd).st_size
        if size and os.pread(self._fd, 1, size - 1) != b"\n":
            data = b"\n" + data  # a torn last line stays a line of its own
        view = memoryview(data)
        while view:
            view = view[os.write(self._fd, view) :]
        os.fsync(self._fd)

    def forget(self, ids: set[str]) -> int:
        """Rewrite the store without the records of ``ids`` (atomically); return how many
        records were dropped.  Garbage lines are dropped too."""
        records, _ = self.records()
        keep = [r for pid, r in records.items() if pid not in ids]
        dropped = len(records) - len(keep)
        fd, tmp = tempfile.mkstemp(prefix=f".{self.path.name}.fresh-", dir=self.path.parent)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            with os.fdopen(os.dup(fd), "wb") as fh:
                fh.write(b"".join(encode(r) for r in keep))
                fh.flush()
                os.fsync(fh.fileno())
            os.fchmod(fd, 0o644)
            fault_point("sweep:fresh-written")
            os.replace(tmp, self.path)
        except BaseException:
            os.close(fd)
            Path(tmp).unlink(missing_ok=True)
            raise
        _fsync_dir(self.path.parent)
        os.close(self._fd)  # the old file and its lock; the new one is locked already
        fcntl.fcntl(fd, fcntl.F_SETFL, fcntl.fcntl(fd, fcntl.F_GETFL) | os.O_APPEND)
        self._fd = fd
        return dropped


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY | os.O_DIRECTORY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)
