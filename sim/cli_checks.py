"""The light checks of the command line (``sim.cli``) that run before a command imports the
modules of its work: the one-line failure (``losim: COMMAND: OPTION: MESSAGE``, exit code 2,
docs/errors.md), the denoiser list, the executor (and the Ray address), and the scenario's
own schema."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import NoReturn

import typer

from models.base.errors import ScenarioError


def _fail(msg: str, code: int = 2) -> NoReturn:
    one_line = " ".join(str(msg).split())  # a message with newlines still ends as ONE line
    typer.echo(f"losim: {one_line}", err=True)
    raise typer.Exit(code)


def _usage_fail(command: str, option: str, msg: str) -> NoReturn:
    """End ``command`` for a bad command line: ``losim: COMMAND: OPTION: MESSAGE``, exit code
    2 (docs/errors.md; ``option`` is the option or the argument's name, ``PATH``)."""
    _fail(f"{command}: {option}: {msg}")


def _denoiser_specs(
    text: str, command: str, option: str = "--denoisers", then: Callable[[], None] | None = None
) -> list[str]:
    """The comma-separated denoiser specs of ``option`` of ``command`` (``filters.spec``); a
    malformed list ends the command with one line, ``losim: COMMAND: OPTION: MESSAGE``.

    ``then`` runs once the list's syntax has passed, before the denoisers' classes are
    imported to complete their parameters (seconds: python-control, scipy, numba): the
    light checks of the command's other inputs (:func:`_check_scenario`)."""
    from filters.spec import SpecError, split_denoiser_specs
    from models.base.names import forbidden_char
    from sim.studies.sweep_identity import denoiser_key

    def fail(msg: str) -> NoReturn:
        _usage_fail(command, option, msg)

    try:
        specs = split_denoiser_specs(text)
    except SpecError as exc:
        fail(str(exc))
    if not specs:
        fail(f"names no denoiser ('{text}'); give a comma-separated list such as none,lowpass")
    if command == "compare":  # before the registry (and its libraries) is loaded
        from sim.studies.compare_configs import check_count

        try:
            check_count(len(specs), command, option, "denoisers")
        except ScenarioError as exc:
            _fail(exc.one_line())
    if then is not None:
        then()
    seen: dict[str, str] = {}  # denoiser_key -> the spec that first gave it
    for spec in specs:
        if bad := forbidden_char(spec):
            fail(f"'{spec}' holds {bad}; a denoiser spec is one line of text")
        try:
            key = denoiser_key(spec)
        except SpecError as exc:  # a parameter value that is not plain YAML data
            fail(str(exc))
        if (why := _spec_problem(spec)) is not None:
            fail(why)
        if (first := seen.get(key)) is not None:
            fail(
                f"'{spec}' is given twice"
                if first == spec
                else f"'{spec}' is the same denoiser as '{first}' once its parameters are completed from their defaults"
            )
        seen[key] = spec
    return specs


def _spec_problem(spec: str) -> str | None:
    """What the denoiser of ``spec`` (well-formed) refuses whatever the command: an unknown
    name, a parameter its ``Params`` does not have or of the wrong type;
    found from the light ``Params`` (:meth:`filters.plugins.Registry.params_class`), before
    the denoisers' libraries are imported.  A missing parameter is left to the command (the
    scenario, the gyro, the plant or the record may complete it)."""
    from pydantic import ValidationError

    from filters.plugins import PluginError
    from filters.registry import REGISTRY
    from filters.spec import parse_denoiser_spec
    from models.base.schema import error_key, error_message

    name, params = parse_denoiser_spec(spec)
    if name not in REGISTRY:
        return REGISTRY.unknown_message(name)
    try:
        params_cls = REGISTRY.params_class(name)
    except PluginError:  # a broken plug-in: the command names it, against its input file
        return None
    given = {k: v for k, v in params.items() if k not in ("from_gyro", "from_plant")}
    try:
        params_cls(**given)
    except ValidationError as exc:
        errs = [e for e in exc.errors() if e.get("type") != "missing"]
        if errs:
            key = ".".join(k for k in ("denoiser.params", error_key(errs[0])) if k)  # as the scenario says it
            return f"'{spec}': {key}: {error_message(errs[0])}"
    except (TypeError, ValueError) as exc:  # a plug-in's Params that is not a pydantic model
        return f"'{spec}': {exc}"
    return None


def _check_executor(command: str, executor: str, address: str | None, file: Path | None = None) -> None:
    """``--executor`` of ``command`` is local or ray; ``--address`` only goes with ray, and
    something that speaks Ray's protocol answers there (a TCP connect and the gRPC
    preface, within :data:`sim.studies.executors.CONNECT_TIMEOUT_S`), found before Ray is
    imported (seconds) and before the scenario is read; refused as ``losim: FILE: --address:
    ...`` (``file``: the command's scenario or sweep file) as the study itself refuses it."""
    if executor not in ("local", "ray"):
        _usage_fail(command, "--executor", f"'{executor}' is not one of local, ray")
    if address is not None and executor != "ray":
        _usage_fail(command, "--address", f"a Ray cluster address needs --executor ray (the executor is {executor})")
    if address is not None:
        from sim.studies.executors import check_address

        try:
            check_address(address, file)
        except ScenarioError as exc:
            _fail(exc.one_line())


def _check_scenario(scenario: Path, sets: list[str], resolvable: bool = False) -> None:
    """Refuse ``scenario`` with ``sets`` for what its schema refuses (YAML, schema, ``--set``:
    ``sim.core.scenario.load_scenario``) before a command imports the modules of its work.

    The command line is light until a command needs more: this module and the dispatch
    import typer, the strict YAML reader and the schema (pydantic), and a command imports the
    simulator, the linear model and the plots (MuJoCo, numba, python-control, scipy,
    matplotlib, rerun: seconds) only once its input has passed these checks, so a refusal
    of the input takes well under a second (``tests/unit/test_import_light.py``).  The
    commands whose own code loads the scenario first (``run``, ``validate``) need not call it.

    ``resolvable``: the command resolves the scenario as it is (``analyze``, ``compare
    --denoisers``), so what :func:`sim.core.resolve.check_light` refuses (its denoiser's and
    blocks' parameters, the files it loads) is refused here too, before those imports.
    """
    from sim.core.scenario import load_scenario

    try:
        scn = load_scenario(scenario, sets)
        if resolvable:
            from sim.core.resolve import check_light

            check_light(scn, scenario)
    except ScenarioError as exc:
        _fail(exc.one_line())
