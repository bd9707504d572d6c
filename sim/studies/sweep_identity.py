"""The identity of a sweep point: everything that determines its result, hashed.

A point's id is the SHA-256 of a canonical JSON document (:func:`point_identity`) holding

- the point's **validated scenario** (the scenario file with the sweep's denoiser, ``set``
  and grid overrides applied), every default filled in: what counts is the values, not
  how they were written (``15`` and ``15.0``, a comment, the order of keys), and ``duration_s``,
  ``seed`` and every other key are in it;
- the **gyro and motor sections merged with their presets** (so an edited preset file
  changes the id), and the **denoiser and optional blocks with their parameters
  completed** from their defaults (``lowpass`` and ``lowpass:cutoff_hz=150`` are the same
  point);
- the **content** (SHA-256) of every file the scenario names: ``gimbal.model_file`` (the
  MJCF) and ``disturbance.base_rate.profile_csv.file`` (the CSV rate profile), resolved
  against the scenario's folder, as the run resolves them;
- the **number of seeds** (the seeds are ``seed .. seed + n - 1``);
- the **code** (:func:`code_fingerprint`): the losim version, the versions of the numeric
  libraries, the origin (distribution and version) of a plug-in denoiser or block, and, in
  a git checkout, the commit and whether the code is dirty (with a digest of the
  uncommitted changes of the code, so two different dirty states are two identities).

A stored point whose id is not one of the sweep's ids is another configuration's result:
it stays in the store but is never reused.
"""

from __future__ import annotations

import hashlib
import importlib.metadata
import json
import os
import platform
import stat
import subprocess
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from sim.core.scenario import Scenario

__all__ = [
    "FORMAT",
    "code_fingerprint",
    "point_identity",
    "identity_id",
    "canonical_json",
    "complete_params",
    "denoiser_key",
    "file_digest",
    "summary",
]

#: Version of the identity and of the store's records; another value never matches.
FORMAT = "losim-sweep-point/1"

#: Libraries whose version can change a result.
_LIBS = ("mujoco", "numpy", "scipy", "control", "numba", "filterpy", "PyWavelets", "pydantic")
#: What counts as the code in a git checkout (docs, tests and outputs do not).
_CODE_PATHS = ("sim", "models", "controllers", "filters", "pyproject.toml")
_REPO = Path(__file__).resolve().parents[2]


def canonical_json(obj: Any) -> str:
    """``obj`` as canonical JSON (sorted keys, no spaces, exact floats)."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), ensure_ascii=True)


def identity_id(identity: dict) -> str:
    """The point id: 20 hex digits of the SHA-256 of the canonical identity."""
    return hashlib.sha256(canonical_json(identity).encode()).hexdigest()[:20]


def _version(dist: str) -> str | None:
    try:
        return importlib.metadata.version(dist)
    except importlib.metadata.PackageNotFoundError:
        return None


def _git(*args: str) -> bytes | None:
    try:
        p = subprocess.run(["git", "-C", str(_REPO), *args], capture_output=True, timeout=30, check=False)
    except (OSError, subprocess.SubprocessError):
        return None
    return p.stdout if p.returncode == 0 else None


def _git_state() -> dict | None:
    """Commit and dirtiness of the checkout losim runs from (None if it is not one)."""
    if not (_REPO / ".git").exists() or not (_REPO / "pyproject.toml").is_file():
        return None
    head = _git("rev-parse", "HEAD")
    if head is None:
        return None
    status = _git("status", "--porcelain=v1", "-z", "--untracked-files=all", "--", *_CODE_PATHS) or b""
    state: dict[str, Any] = {"commit": head.decode().strip(), "dirty": bool(status)}
    if status:
        h = hashlib.sha256(status)
        h.update(_git("diff", "HEAD", "--binary", "--", *_CODE_PATHS) or b"")
        for entry in status.split(b"\0"):
            if entry.startswith(b"?? "):  # an untracked code file: its content counts too
                f = _REPO / entry[3:].decode(errors="replace")
                h.update(entry + (f.read_bytes() if f.is_file() else b""))
        state["changes"] = h.hexdigest()[:20]
    return state


def code_fingerprint() -> dict:
    """The code part of every point's identity (computed once per sweep: it runs git)."""
    return {
        "losim": _version("losim"),
        "python": platform.python_version(),
        "libs": {d: _version(d) for d in _LIBS},
        "git": _git_state(),
    }


def file_digest(path: Path, max_bytes: int | None = None) -> str:
    """SHA-256 of a regular file's content, read in blocks; ``"missing"`` for no file (or one
    that cannot be read), ``"not a regular file"`` for a folder, device, pipe or socket (never
    opened to block on or read forever), ``"larger than N bytes"`` beyond ``max_bytes``
    (only what a file growing while read shows: :func:`point_identity` refuses those first)."""
    try:
        if not stat.S_ISREG(os.stat(path).st_mode):
            return "not a regular file"
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except (OSError, ValueError):
        return "missing"
    h = hashlib.sha256()
    n = 0
    with os.fdopen(fd, "rb") as fh:
        try:
            if not stat.S_ISREG(os.fstat(fd).st_mode):  # (swapped since the stat)
                return "not a regular file"
            while block := fh.read(2**20):
                n += len(block)
                if max_bytes is not None and n > max_bytes:
                    return f"larger than {max_bytes} bytes"
                h.update(block)
        except OSError:
            return "missing"
    return h.hexdigest()


def _named_files(scn: Scenario, file: Path) -> dict[str, Path]:
    """Every file the scenario names, by key, resolved as the run resolves it
    (:func:`sim.core.inputs.loaded_files`)."""
    from sim.core.inputs import loaded_files

    return loaded_files(scn, file)


def complete_params(registry: Any, name: str, params: dict) -> tuple[dict, str | None]:
    """``params`` completed with the defaults of ``registry[name].Params``, and the plug-in's
    origin (None for a built-in); as given when the name or the parameters are not valid
    (the validation of the point reports that).  A built-in's ``Params`` is taken from its
    light module (:meth:`filters.plugins.Registry.params_class`), without its class."""
    try:
        params_cls = registry.params_class(name)
        origin = registry.origin(name)
    except Exception:  # noqa: BLE001 - unknown or broken: validation reports it
        return dict(params), None
    given = dict(params)
    flags = {k: True for k in ("from_gyro", "from_plant") if given.pop(k, False)}
    if flags:  # derived from the gyro / plant (both in the identity): keep what was given
        return {**given, **flags}, None if origin == "built-in" else origin
    try:
        full = params_cls(**given).model_dump(mode="json")
    except Exception:  # noqa: BLE001 - invalid parameters: validation reports them
        full = given
    return full, None if origin == "built-in" else origin


def denoiser_key(spec: str) -> str:
    """What makes two denoiser specs (``name:param=value...``, :mod:`filters.spec`) the same
    denoiser: its name and its parameters completed from their defaults
    (:func:`complete_params`), as canonical JSON; ``lowpass`` and ``lowpass:cutoff_hz=150``
    have one key.  The rule a sweep's point identity applies, for ``--denoisers`` lists.

    Raises
    ------
    filters.spec.SpecError
        ``spec`` is malformed.
    """
    from filters.registry import REGISTRY
    from filters.spec import parse_denoiser_spec

    name, params = parse_denoiser_spec(spec)
    return canonical_json([name, complete_params(REGISTRY, name, params)[0]])


def memoized(memo: dict | None, tag: str, obj: Any, fn: Any) -> Any:
    """``fn()``, kept in ``memo`` for the object ``obj`` (by identity; the entry holds
    ``obj``, so its id is not reused while it is there): the points of one sweep share the
    sections that do not change between them (``sim.studies.sweep_plan``), so what is
    derived from one section is derived once.  ``memo`` None: ``fn()``."""
    if memo is None:
        return fn()
    key = (tag, id(obj))
    hit = memo.get(key)
    if hit is None or hit[0] is not obj:
        hit = memo[key] = (obj, fn())
    return hit[1]


def point_identity(
    scn: Scenario, file: Path, n_seeds: int, code: dict, digests: dict | None = None, memo: dict | None = None
) -> dict:
    """The identity document of one point (see the module docstring).

    Parameters
    ----------
    scn : Scenario
        The point's validated scenario.
    file : Path
        The scenario file (relative paths in it are resolved against its folder).
    n_seeds : int
        Seeds per point.
    code : dict
        :func:`code_fingerprint` of this sweep.
    digests : dict, optional
        A cache of file digests by path, shared by the points of one sweep.
    memo : dict, optional
        A cache of what is derived from one section object (:func:`memoized`), shared by
        the points of one sweep.

    Raises
    ------
    ScenarioError
        An unknown or invalid gyro or motor preset; a loaded file that is missing, not a
        regular file or beyond its cap (:func:`sim.core.loaded_files.check_loaded_file`).
    """
    from controllers.blocks.registry import BLOCKS
    from filters.registry import REGISTRY
    from models.gyro import resolve_gyro
    from models.motor import resolve_motor

    file = Path(file)
    doc = scn.model_dump(mode="json")
    doc["gyro"] = memoized(memo, "gyro", scn.gyro, lambda: resolve_gyro(scn.gyro, file).model_dump(mode="json"))
    for axis in ("azimuth", "elevation"):
        cfg = getattr(scn.motor, axis)
        doc["motor"][axis] = memoized(
            memo,
            f"motor.{axis}",
            cfg,
            lambda cfg=cfg, axis=axis: resolve_motor(cfg, f"motor.{axis}", file).model_dump(mode="json"),
        )
    plugins = {}
    den = scn.denoiser
    params, origin = memoized(memo, "denoiser", den, lambda: complete_params(REGISTRY, den.name, den.params))
    doc["denoiser"] = {"name": scn.denoiser.name, "params": params}
    if origin:
        plugins[f"denoiser.{scn.denoiser.name}"] = origin
    for name, p in (scn.blocks or {}).items():
        doc["blocks"][name], origin = complete_params(BLOCKS, name, p or {})
        if origin:
            plugins[f"blocks.{name}"] = origin
    from sim.core.loaded_files import FILE_CAPS, check_loaded_file

    files = {}
    for key, path in _named_files(scn, file).items():
        if digests is not None and (key, path) in digests:
            files[key] = digests[key, path]
            continue
        check_loaded_file(key, path)  # a pipe would block the hash, a device never end it
        files[key] = file_digest(path, FILE_CAPS[key][0])
        if digests is not None:
            digests[key, path] = files[key]
    return {
        "format": FORMAT,
        "scenario": doc,
        "files": files,
        "n_seeds": int(n_seeds),
        "code": {**code, "plugins": plugins},
    }


def summary(identity: dict) -> dict:
    """What a stored record says about its identity (enough to see why a point reran)."""
    scn = identity["scenario"]
    return {
        "scenario_sha": hashlib.sha256(canonical_json(scn).encode()).hexdigest()[:20],
        "seeds": [scn["seed"] + i for i in range(identity["n_seeds"])],
        "duration_s": scn["duration_s"],
        "files": identity["files"],
        "code": identity["code"],
    }
