"""Checks of the command line's option values (``sim.cli``): each a typer callback that
raises ``typer.BadParameter``, which ``sim.cli_contract`` prints as one line,
``losim: COMMAND: OPTION: MESSAGE``, exit code 2 (docs/errors.md)."""

from __future__ import annotations

import math
import re
import socket
from pathlib import Path

import typer

from models.base.names import forbidden_char
from sim.core.limits import MAX_SEEDS

__all__ = [
    "MAX_SEEDS",
    "MAX_WORKERS",
    "MAX_REPEATS",
    "positive_finite",
    "port",
    "port_busy",
    "out_dir",
    "address",
    "nonempty",
]

#: Caps on the command line's counts (docs/errors.md, "Limits"): a batch is one MuJoCo
#: Batch in one process, a sweep's pool one process per worker on this machine.
MAX_WORKERS = 64
MAX_REPEATS = 1_000


def positive_finite(value: float | None) -> float | None:
    """An option that must be a finite number > 0 within the shared bound of every number,
    :data:`models.base.schema.MIN_MAGNITUDE` to :data:`models.base.schema.MAX_MAGNITUDE`
    (click's ranges let NaN through; ``--sample-hz 1e300`` overflowed the fits)."""
    from models.base.schema import MAX_MAGNITUDE, MIN_MAGNITUDE

    if value is not None and not (math.isfinite(value) and value > 0):
        raise typer.BadParameter(f"must be a finite number > 0, got {value:g}")
    if value is not None and not MIN_MAGNITUDE <= value <= MAX_MAGNITUDE:
        raise typer.BadParameter(
            f"{value:g} is outside the sane range: a number is {MIN_MAGNITUDE:g} to {MAX_MAGNITUDE:g} "
            "(docs/scenario-reference.md)"
        )
    return value


def port(value: int) -> int:
    """A TCP port option (``--web-port``, ``--grpc-port``): 1..65535
    (:func:`sim.output.viewer.check_port`)."""
    from sim.output.viewer import check_port

    try:
        check_port(value)
    except ValueError as exc:
        raise typer.BadParameter(str(exc)) from None
    return value


def port_busy(port: int) -> str:
    """Why ``127.0.0.1:port`` cannot be bound now ("" if it can)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        try:
            sock.bind(("127.0.0.1", port))
        except OSError as exc:
            return exc.strerror or str(exc)
    return ""


def out_dir(value: Path | None) -> Path | None:
    """``--out``: never the working folder or a folder above it (the output folder is
    replaced as a whole; ``--out ""`` is the working folder)."""
    if value is None:
        return value
    from sim.core.outdir import encloses_here

    if str(value).strip() in ("", "."):
        raise typer.BadParameter("must name a folder (it is replaced as a whole), not the current folder")
    bad = forbidden_char(str(value))
    if bad:
        raise typer.BadParameter(f"'{value}' holds {bad}; a folder name may not")
    if where := encloses_here(value):  # the rule of the output folder checks, said as the option's
        raise typer.BadParameter(f"'{value}' is {where}; the output folder is replaced whole")
    return value


def address(value: str | None) -> str | None:
    """``--address``: ``auto``, ``HOST:PORT`` or ``ray://HOST:PORT``."""
    if value is None or value == "auto":
        return value
    from sim.output.viewer import check_port

    m = re.fullmatch(r"(?:ray://)?\[?[A-Za-z0-9_.:-]+?\]?:(\d+)", value.strip())
    try:
        if not m:
            raise ValueError
        check_port(int(m.group(1)))
    except ValueError:
        raise typer.BadParameter(f"'{value}' is not auto, HOST:PORT or ray://HOST:PORT") from None
    return value


def nonempty(value: str | None) -> str | None:
    """An option that must not be empty or blank (``--column``)."""
    if value is not None and not value.strip():
        raise typer.BadParameter("must not be empty")
    return value
