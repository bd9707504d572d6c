"""The one reader of the text files a scenario or a command loads: size cap, gzip, BOM, UTF-8.

Every text input but YAML (which :mod:`models.base.yamlio` reads, its encoding detected by
the YAML parser) goes through :func:`read_text`: the base-rate profile CSV
(:mod:`models.disturbance_profile`), a gimbal's ``model_file`` (MJCF,
:mod:`sim.core.loaded_files`) and the gyro records of ``fit-gyro`` and ``denoise``
(:mod:`sim.tools.gyro_record`).  One behaviour for all of them:

* a missing path, a folder or anything but a regular file is refused, as is a file larger
  than the caller's cap, before a byte is read (the size is taken from ``stat``);
* gzip data (the magic bytes ``1f 8b``, whatever the file's name) is decompressed, reading
  at most the cap plus one byte: a small file that inflates beyond the cap is refused too;
* a UTF-8 byte-order mark at the start is dropped; a UTF-16 or UTF-32 mark, a NUL byte
  (binary data) or bytes that are not UTF-8 are refused, naming the offset;
* every refusal is a :class:`models.base.errors.ScenarioError` against the file and the
  key the caller names, so the command line prints it as one line, exit code 2.
"""

from __future__ import annotations

import codecs
import errno
import gzip
import io
import os
import stat
import zlib
from pathlib import Path

from models.base.errors import ScenarioError

__all__ = ["read_text", "check_regular", "not_regular", "text_size_estimate", "size_text"]

_BOMS = (
    (codecs.BOM_UTF32_LE, "UTF-32"),
    (codecs.BOM_UTF32_BE, "UTF-32"),
    (codecs.BOM_UTF16_LE, "UTF-16"),
    (codecs.BOM_UTF16_BE, "UTF-16"),
)


def size_text(n: int) -> str:
    """A byte count for a message: ``512 bytes``, ``3.2 MiB``, ``3 GiB``."""
    for unit, div in (("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if n >= div:
            return f"{n / div:.4g} {unit}"
    return f"{n} bytes"


def read_text(path: str | Path, key: str, max_bytes: int, what: str, why: str = "") -> str:
    """The text of ``path`` (module docstring: cap, gzip, BOM, UTF-8).

    Parameters
    ----------
    path
        The file.
    key
        The scenario key or command-line option that named it, for the error.
    max_bytes
        The largest text accepted, bytes (after gunzip).
    what
        What the file is, for the messages (``"profile CSV"``, ``"MJCF model"``).
    why
        Why the cap is what it is, appended to its message.

    Raises
    ------
    ScenarioError
        Against ``path`` and ``key``: not a regular file, larger than ``max_bytes``,
        unreadable, corrupt gzip data, not UTF-8 text.
    """
    path = Path(path)
    check_regular(path, key, max_bytes, what, why)
    cap = _cap_text(max_bytes, what, why)
    try:
        with path.open("rb") as fh:
            raw = fh.read(max_bytes + 1)
    except OSError as exc:
        raise ScenarioError(path, key, f"cannot read the {what} file: {exc.strerror or exc}") from None
    if raw[:2] == b"\x1f\x8b":
        try:
            with gzip.GzipFile(fileobj=io.BytesIO(raw)) as gz:
                raw = gz.read(max_bytes + 1)
        except (OSError, EOFError, zlib.error) as exc:
            raise ScenarioError(path, key, f"corrupt gzip data: {exc}") from None
    if len(raw) > max_bytes:
        raise ScenarioError(path, key, f"more than {size_text(max_bytes)} once decompressed; {cap}")
    return _decode(raw, path, key, what)


def _cap_text(max_bytes: int, what: str, why: str) -> str:
    return f"at most {size_text(max_bytes)} of {what} text is read" + (f" ({why})" if why else "")


#: What a file of each ``stat`` type is, for messages (a regular file is not here).
_KINDS = (
    (stat.S_ISDIR, "a folder"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISFIFO, "a FIFO (a named pipe)"),
    (stat.S_ISSOCK, "a socket"),
)


def not_regular(path: str | Path, what: str) -> str | None:
    """None if ``path`` is a regular file (a link to one included); else what it is, as a
    message: ``no such WHAT file`` only when nothing is there, else ``is a folder`` (a
    character device such as ``/dev/stdin`` of a terminal or ``/dev/zero``, a FIFO such as
    ``/dev/stdin`` of a pipe, a socket, a link to nothing, a loop of links), ``not a WHAT
    file``; from ``stat`` alone (a pipe or a device is never opened)."""
    try:
        st = os.stat(path)
    except ValueError:  # a NUL byte in the name
        return f"no such {what} file (the name holds a NUL byte)"
    except OSError as exc:
        if exc.errno == errno.ENOENT:
            try:
                os.lstat(path)
            except OSError:
                return f"no such {what} file"
            return f"is a symbolic link to nothing, not {_a(what)} {what} file"
        if exc.errno == errno.ELOOP:
            return f"is a loop of symbolic links, not {_a(what)} {what} file"
        if exc.errno == errno.ENAMETOOLONG:
            return f"no such {what} file (the name is too long)"
        return f"cannot be looked at ({exc.strerror or exc}), so it cannot be read as {_a(what)} {what} file"
    if stat.S_ISREG(st.st_mode):
        return None
    kind = next((name for test, name in _KINDS if test(st.st_mode)), "not a regular file")
    return f"is {kind}, not {_a(what)} {what} file"


def _a(word: str) -> str:
    """The article before ``word``: ``an`` before a vowel, or an acronym read from a letter
    whose name starts with one (``an MJCF``, ``a CSV``)."""
    acronym = word[:2].isupper()
    return "an" if word[:1] in ("AEFHILMNORSX" if acronym else "aeiouAEIOU") else "a"


def check_regular(path: str | Path, key: str, max_bytes: int, what: str, why: str = "") -> int:
    """The size of ``path``, from ``stat`` without opening it (a pipe would block, a device
    could answer forever); what :func:`read_text` refuses before reading is refused here.

    Raises
    ------
    ScenarioError
        Against ``path`` and ``key``: missing, a folder, not a regular file (a device, a
        pipe, a socket), unreadable, or larger than ``max_bytes``.
    """
    path = Path(path)
    if (why_not := not_regular(path, what)) is not None:
        raise ScenarioError(path, key, why_not)
    try:
        size = path.stat().st_size
    except (OSError, ValueError) as exc:
        why_not = getattr(exc, "strerror", None) or exc
        raise ScenarioError(path, key, f"cannot read the {what} file: {why_not}") from None
    if size > max_bytes:
        raise ScenarioError(path, key, f"{size_text(size)}; {_cap_text(max_bytes, what, why)}")
    return size


def text_size_estimate(path: str | Path) -> int:
    """The size of ``path``'s text once decompressed, bytes, without reading it: the file's
    size, or for gzip data (magic bytes ``1f 8b``) the larger of that and the size its trailer
    records (ISIZE, the last member's size modulo 2^32: an estimate, which the cap of
    :func:`read_text` bounds anyway); 0 for a file that cannot be looked at (the read names it)."""
    try:
        with Path(path).open("rb") as fh:
            size = os.fstat(fh.fileno()).st_size
            if fh.read(2) != b"\x1f\x8b" or size < 18:  # a gzip member is at least 18 bytes
                return size
            fh.seek(size - 4)
            return max(size, int.from_bytes(fh.read(4), "little"))
    except (OSError, ValueError):
        return 0


def _decode(raw: bytes, path: Path, key: str, what: str) -> str:
    for bom, name in _BOMS:
        if raw.startswith(bom):
            raise ScenarioError(path, key, f"the {what} file is {name} text; save it as UTF-8")
    raw = raw.removeprefix(codecs.BOM_UTF8)
    nul = raw.find(b"\x00")
    if nul >= 0:
        raise ScenarioError(path, key, f"binary data, not a {what} text file (a NUL byte at offset {nul})")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ScenarioError(
            path,
            key,
            f"not UTF-8 text (byte 0x{raw[exc.start]:02x} at offset {exc.start}); save the {what} file as UTF-8",
        ) from None
