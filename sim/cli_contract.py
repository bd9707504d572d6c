"""The command line's exit-code contract, applied once for every ``losim`` command.

``docs/errors.md`` ("Exit codes") is the contract; this module enforces the parts that no
single command can:

* a command-line usage error (missing argument, bad option value, unknown option or
  command) is ONE line on stderr, ``losim: COMMAND: OPTION: MESSAGE``, exit code 2, instead
  of click's boxed message;
* an unexpected exception (a bug: every expected failure has its own one line) is ONE line
  naming the exception and the file its full traceback was written to
  (``$TMPDIR/losim-crash-<time>-<pid>.txt``), exit code 3;
* a write that does not fit (``ENOSPC``, ``EDQUOT``, ``EFBIG``, ``EROFS``: a disk that filled while the
  command ran, after its up-front space check) is ONE line naming the folder, exit code 2;
* Ctrl-C is ``losim: interrupted``, exit code 130; a closed stdout pipe ends quietly
  with 141 (``128 + SIGPIPE``), as a shell pipeline expects.

It is the click group class of the typer app (``typer.Typer(cls=LosimGroup)``), so it
holds for the console script, for ``python -m sim.cli`` and for ``typer.testing.CliRunner``
alike.  ``LOSIM_TEST_CRASH=COMMAND`` (or ``1``: any command) raises an exception inside
that command: a hook for the test of the exit-3 path only (like ``LOSIM_FAULT``).
"""

from __future__ import annotations

import datetime as _dt
import errno
import os
import re
import sys
import tempfile
import traceback
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from typer.core import TyperGroup
from typer.exceptions import Abort

from sim.core.outpath import DISK_FULL

try:  # typer >= 0.2x runs on its own copy of click
    from typer._click import core as _core
    from typer._click import exceptions as _exc
    from typer._click import utils as _utils
except ImportError:  # pragma: no cover - older typer on click itself
    from click import core as _core
    from click import exceptions as _exc
    from click import utils as _utils

__all__ = ["LosimGroup", "usage_line", "write_crash_report", "CRASH_ENV", "EXIT_INTERNAL"]

CRASH_ENV = "LOSIM_TEST_CRASH"
EXIT_USAGE = 2
EXIT_INTERNAL = 3


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def usage_line(exc: _exc.UsageError) -> str:
    """``losim: COMMAND: OPTION: MESSAGE`` for a click usage error (one line)."""
    try:
        return _usage_line(exc)
    except Exception:  # noqa: BLE001 - never let the error message itself fail
        return _one_line(f"losim: {exc.format_message()}")


def _usage_line(exc: _exc.UsageError) -> str:
    ctx = exc.ctx
    parts = ["losim"]
    if ctx is not None and ctx.parent is not None and ctx.info_name:
        parts.append(ctx.info_name)  # the sub-command (losim itself is the root)
    if isinstance(exc, _exc.NoSuchOption):
        msg = f"{exc.option_name}: no such option"
        if exc.possibilities:
            msg += f" (did you mean {', '.join(sorted(exc.possibilities))}?)"
        parts.append(msg)
    elif isinstance(exc, _exc.BadParameter):
        param = exc.param
        hint = exc.param_hint
        if hint is None and param is not None:
            if getattr(param, "param_type_name", "") == "argument":
                hint = str(getattr(param, "metavar", None) or param.name or "argument").upper()
            else:
                hint = "/".join(getattr(param, "opts", None) or [str(param.name)])
        if isinstance(hint, (list, tuple)):
            hint = "/".join(hint)
        if isinstance(exc, _exc.MissingParameter):
            kind = exc.param_type or (param.param_type_name if param is not None else "parameter")
            msg = f"missing {kind}" + (f": {exc.message}" if exc.message else "")
        else:
            msg = exc.message
        parts += [str(hint).strip("'\""), msg] if hint else [msg]
    elif (m := re.fullmatch(r"No such command '(.*)'\.?", exc.message)) is not None:
        group = ctx.command if ctx is not None else None
        cmds = ", ".join(group.list_commands(ctx)) if hasattr(group, "list_commands") else ""
        parts += [m.group(1), "no such command" + (f"; the commands are {cmds}" if cmds else "")]
    else:
        parts.append(exc.format_message())
    return _one_line(": ".join(p.rstrip(".") if i == len(parts) - 1 else p for i, p in enumerate(parts)))


def _disk_full_line(exc: OSError) -> str:
    """The one line of a write that did not fit: the file or folder, why, what is left."""
    where = exc.filename or "losim"
    why = {
        errno.ENOSPC: "no space left on the device",
        errno.EDQUOT: "the disk quota is used up",
        errno.EROFS: "the file system became read-only",
    }.get(exc.errno or 0, "the file grew past the file-size limit (ulimit -f)")
    return _one_line(
        f"losim: {where}: {why} while writing the output; nothing half-written is left (an output "
        "folder keeps its previous content, a sweep the points already stored): free some space, or "
        "choose another --out, and run again"
    )


def write_crash_report(exc: BaseException, argv: Sequence[str]) -> Path:
    """Write the traceback of ``exc`` to ``$TMPDIR/losim-crash-<time>-<pid>.txt``; return the path."""
    stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    fd, name = tempfile.mkstemp(prefix=f"losim-crash-{stamp}-{os.getpid()}-", suffix=".txt")
    with os.fdopen(fd, "w", encoding="utf-8", errors="replace") as fh:
        fh.write(f"losim {' '.join(argv)}\ncwd: {os.getcwd()}\npython: {sys.version.split()[0]}\n\n")
        fh.write("".join(traceback.format_exception(exc)))
    return Path(name)


@contextmanager
def _quiet_libraries() -> Iterator[None]:
    """No library chatter on stderr while a command runs: Python warnings (numpy's
    overflow warnings, SciPy's conditioning warnings) unless the user asked for them with
    ``-W``/``PYTHONWARNINGS``, and MuJoCo's warning text (printed, and appended to
    ``MUJOCO_LOG.TXT`` in the working folder), the rerun SDK's log; the commands report what
    matters themselves (an instability ends the run diverged, ``sim.core.runner``; a full
    disk is one line): :mod:`sim.core.quiet`."""
    from sim.core.quiet import quiet_mujoco, quiet_python_warnings, quiet_rerun

    with quiet_mujoco(), quiet_python_warnings(), quiet_rerun():
        yield


def _die(line: str, code: int) -> None:
    try:
        sys.stderr.write(line + "\n")
        sys.stderr.flush()
    except OSError:  # stderr closed too: the exit code still says it
        pass
    sys.exit(code)


class LosimGroup(TyperGroup):
    """The typer group of ``losim`` with the exit-code contract of the module docstring."""

    def resolve_command(
        self, ctx: _core.Context, args: list[str]
    ) -> tuple[str | None, _core.Command | None, list[str]]:
        name, cmd, rest = super().resolve_command(ctx, args)
        hook = os.environ.get(CRASH_ENV)
        if hook and not ctx.resilient_parsing and hook in ("1", name):
            # test-only (docs/errors.md): an unexpected exception where the command runs
            raise RuntimeError(f"{CRASH_ENV} test hook: injected failure in '{name}'")
        return name, cmd, rest

    def main(
        self,
        args: Sequence[str] | None = None,
        prog_name: str | None = None,
        complete_var: str | None = None,
        standalone_mode: bool = True,
        **extra: Any,
    ) -> Any:
        if not standalone_mode:
            return super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
        argv = list(sys.argv[1:] if args is None else args)
        try:
            with _quiet_libraries():
                rv = super().main(argv, prog_name, complete_var, standalone_mode=False, **extra)
        except _exc.NoArgsIsHelpError as exc:
            exc.show()  # `losim` alone (or a group without its command): the help, as before
            sys.exit(EXIT_USAGE)
        except _exc.UsageError as exc:
            _die(usage_line(exc), EXIT_USAGE)
        except _exc.ClickException as exc:  # a FileError and the like: no command name known
            _die(_one_line(f"losim: {exc.format_message()}"), exc.exit_code or EXIT_USAGE)
        except (Abort, KeyboardInterrupt):
            _die("losim: interrupted", 130)
        except OSError as exc:
            if exc.errno == errno.EPIPE:  # stdout closed by the reader (| head)
                try:
                    sys.stdout = _utils.PacifyFlushWrapper(sys.stdout)  # type: ignore[assignment]
                except Exception:  # noqa: BLE001 - best effort while exiting
                    pass
                sys.exit(141)
            if exc.errno in DISK_FULL:  # the disk filled (or a quota or size limit was hit) meanwhile
                _die(_disk_full_line(exc), EXIT_USAGE)
            self._internal(exc, argv)
        except Exception as exc:  # noqa: BLE001 - the contract: no traceback, one line, exit 3
            self._internal(exc, argv)
        sys.exit(rv if isinstance(rv, int) else 0)

    @staticmethod
    def _internal(exc: BaseException, argv: Sequence[str]) -> None:
        try:
            path = write_crash_report(exc, argv)
            where = f"the full trace is in {path}"
        except OSError as werr:
            where = f"no trace file could be written ({werr.strerror})"
        name = type(exc).__name__
        text = _one_line(str(exc))[:200]
        _die(
            f"losim: internal error: {name}{': ' + text if text else ''}; {where}; please report it",
            EXIT_INTERNAL,
        )
