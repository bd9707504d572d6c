"""The command line's contract as one reusable oracle: :func:`violations`.

Whatever the input, a ``losim`` invocation ends in exactly one of these ways (README, "Exit
codes and outputs"; docs/errors.md):

* **exit 2**, bad input: stderr is exactly ONE line starting with ``losim: `` (a short one:
  a message quotes at most an excerpt of the input), and nothing is left on disk: no
  output folder, no hidden temporary folder beside it, nothing new in the working folder;
* **exit 1**, a run diverged (only for the commands that simulate): the output folder
  exists and its metrics say ``diverged`` with a ``reason`` (or ``unstable_linear``, with a
  ``reason``: an unstable loop run as ``controller.allow_unstable`` asks);
* **exit 0**: the outputs exist and every metric is a finite number (or null with a
  reason); a run that MuJoCo reported unstable is not ``ok``;

and always: no traceback (no exception escapes the CLI), no other exit code (3 is "an
internal error": a bug found), no death by a signal, within its time bound, no process
left running, nothing written outside the output folder.

``violations(outcome, expect)`` returns the list of broken rules (empty: the contract
held), so any test can assert on it.
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sim.api import METRIC_KEYS  # the metrics a run writes: one list, not a copy
from tests.fuzz.runner import Outcome

#: A line longer than this quotes more than "a short excerpt" of the input.
MAX_LINE = 1000
#: MuJoCo's warning when the simulation goes unstable (mj_warning text).
MUJOCO_UNSTABLE = ("Nan, Inf or huge value", "The simulation is unstable")
#: Printed by the fuzz's !!python/object/apply tag if a loader ever ran it.
PWNED = "FUZZ-PWNED"
#: The statuses of a run that exit 1: diverged, or finished with an unstable linear loop that
#: controller.allow_unstable let through (docs/errors.md).
NOT_OK = ("diverged", "unstable_linear")
#: Commands that simulate, and may therefore exit 1 (diverged).
SIMULATING = {"run", "compare", "sweep", "analyze"}
AXES = ("azimuth", "elevation")


@dataclass
class Expect:
    """What the oracle needs to know about the invocation besides its outcome.

    ``command``: the losim command; ``out``: the output folder (None: the command has
    none); ``case_dir``: the working folder, which held only ``inputs`` before the call;
    ``time_bound``: seconds; ``sandbox``: an ancestor of ``case_dir`` that holds nothing
    but the folders down to it (writes outside the working folder show there).
    """

    command: str
    case_dir: Path
    out: Path | None = None
    inputs: frozenset[str] = frozenset()
    time_bound: float = 20.0
    extra: dict[str, Any] = field(default_factory=dict)
    sandbox: Path | None = None  # an ancestor of case_dir that holds nothing else


def _is_num(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _bad_numbers(doc: Any, where: str = "") -> list[str]:
    """Paths of the non-finite numbers in a parsed JSON/YAML document."""
    bad: list[str] = []
    if isinstance(doc, dict):
        for k, v in doc.items():
            bad += _bad_numbers(v, f"{where}.{k}" if where else str(k))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            bad += _bad_numbers(v, f"{where}.{i}")
    elif _is_num(doc) and not math.isfinite(doc):
        bad.append(where)
    return bad


def _has_reason(d: dict) -> bool:
    return any("reason" in str(k) and v for k, v in d.items())


def _run_doc(doc: dict) -> list[str]:
    """Rules of one run's metrics (a run of metrics.json: status, axes, reason)."""
    out = []
    status = doc.get("status")
    if status == "diverged":
        if not doc.get("reason"):
            out.append("metrics: a diverged run without a reason")
        return out
    if status == "unstable_linear" and not doc.get("reason"):
        out.append("metrics: an unstable_linear run without a reason")
    elif status not in ("ok", "unstable_linear"):
        return [f"metrics: status {status!r} is neither ok, diverged nor unstable_linear"]
    axes = doc.get("axes") or {}
    for axis in AXES:
        m = axes.get(axis)
        if not isinstance(m, dict) or not any(k in m for k in METRIC_KEYS):
            out.append(f"metrics: status ok but no metrics for {axis} (axes: {sorted(axes)})")
            continue
        for k in METRIC_KEYS:
            v = m.get(k, "absent")
            if v is None and not (_has_reason(m) or _has_reason(doc)):
                out.append(f"metrics: status ok with {axis}.{k} null and no reason")
            elif _is_num(v) and not math.isfinite(v):
                out.append(f"metrics: status ok with {axis}.{k} = {v}")
    return out


def _metrics_json(path: Path, code: int) -> list[str]:
    if not path.is_file():
        return [f"exit {code} without {path.name}"]
    try:
        doc = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        return [f"{path.name} is not valid JSON: {exc}"]
    runs = doc.get("runs") or [doc]
    out = []
    bad = doc.get("status")  # diverged, or finished with an unstable linear loop (controller.allow_unstable)
    if code == 1 and (bad not in NOT_OK or not any(r.get("status") == bad for r in runs)):
        out.append(f"exit 1 but metrics.json status is {doc.get('status')!r}")
    if code == 0 and doc.get("status") != "ok":
        out.append(f"exit 0 but metrics.json status is {doc.get('status')!r}")
    for r in runs:
        out += _run_doc(r)
    return out


def _outputs(e: Expect, code: int) -> list[str]:
    """Rules of the output folder after exit 0 or 1."""
    if e.out is None:
        return []
    if not e.out.is_dir():
        return [f"exit {code} without the output folder {e.out}"]
    out: list[str] = []
    if e.command == "run":
        out += _metrics_json(e.out / "metrics.json", code)
        if code == 0 and e.extra.get("recording") and not (e.out / "recording.rrd").is_file():
            out.append("exit 0, output.recording on, but no recording.rrd")
    elif e.command == "compare":
        for name in ("compare.csv", "summary.json"):
            if not (e.out / name).is_file():
                out.append(f"exit {code} without {name}")
        if (e.out / "compare.csv").is_file():
            rows = list(csv.DictReader((e.out / "compare.csv").open()))
            if code == 1 and not any(r.get("status") in NOT_OK for r in rows):
                out.append("exit 1 but no diverged (or unstable_linear) row in compare.csv")
            for r in rows:
                if r.get("status") not in ("ok", "unstable_linear"):
                    continue
                for k in METRIC_KEYS:
                    v = r.get(k)
                    if v is None:
                        continue
                    try:
                        fv = float(v)
                    except ValueError:
                        fv = math.nan
                    if not math.isfinite(fv):
                        out.append(f"compare.csv: status ok with {k} = {v!r} ({r.get('config')}, {r.get('axis')})")
                        break
    elif e.command == "sweep":
        from sim.studies.sweep_store import DEFAULT_STORE

        store = e.extra.get("store") or e.out / DEFAULT_STORE
        if not Path(store).is_file():
            out.append(f"exit {code} without the store {store}")
        if code == 0 and not (e.out / "best_denoiser.png").is_file():
            out.append("exit 0 without best_denoiser.png")
    elif e.command == "fit-gyro":
        out += _fit_outputs(e.out)
    return out


def _fit_outputs(out_dir: Path) -> list[str]:
    import yaml

    out = []
    fits = sorted(out_dir.glob("*_fit.json"))
    presets = [p for p in out_dir.glob("*.yaml") if not p.name.endswith("_ar.yaml")]
    if not fits or not presets:
        return [f"fit-gyro exit 0 without its preset and _fit.json (found {sorted(p.name for p in out_dir.iterdir())})"]
    for p in presets:
        try:
            bad = _bad_numbers(yaml.safe_load(p.read_text()))
        except yaml.YAMLError as exc:
            bad = [f"unreadable: {exc}"]
        out += [f"{p.name}: non-finite {b}" for b in bad]
    for p in fits:
        try:
            json.loads(p.read_text(), parse_constant=lambda c: (_ for _ in ()).throw(ValueError(c)))
        except ValueError as exc:
            out.append(f"{p.name}: not strict JSON ({exc})")
    return out


def _new_entries(e: Expect) -> list[str]:
    """What the call created besides its inputs and its output folder: in the working
    folder, and (with ``e.sandbox``) anywhere else in the sandbox, whose only other content
    is the chain of folders down to the working folder.  ``e.extra["allowed"]``: absolute
    paths the invocation was asked to write (a sweep's ``store``)."""
    allowed = {Path(p) for p in e.extra.get("allowed", ())}
    keep = set(e.inputs)
    if e.out is not None:
        allowed.add(e.out)
    found = [p for p in e.case_dir.iterdir() if p.name not in keep and p not in allowed]
    if e.sandbox is not None:
        level = e.case_dir
        while level != e.sandbox and e.sandbox in level.parents:
            found += [p for p in level.parent.iterdir() if p != level and p not in allowed]
            level = level.parent
    return sorted(str(p.relative_to(e.sandbox)) if e.sandbox else p.name for p in found)


def where_raised(outcome: Outcome) -> str:
    """``Type at file:line (function)`` of an escaped exception: its last project frame."""
    exc = outcome.exception
    if not exc:
        return ""
    frames = exc.get("frames") or []
    proj = [f for f in frames if any(f"/{p}/" in f[0] for p in ("sim", "models", "controllers", "filters"))]
    f = (proj or frames or [["?", 0, "?"]])[-1]
    return f"{exc['type']} at {_short(f[0])}:{f[1]} ({f[2]})"


def _short(path: str) -> str:
    for p in ("/sim/", "/models/", "/controllers/", "/filters/", "/site-packages/"):
        if p in path:
            return p.strip("/") + "/" + path.split(p, 1)[1] if p != "/site-packages/" else path.split(p, 1)[1]
    return path


def hang_site(outcome: Outcome) -> str:
    """The innermost project frame of the main thread when the time bound struck."""
    lines = [ln.strip() for ln in outcome.hang.splitlines() if ln.strip().startswith("File ")]
    proj = [ln for ln in lines if any(f"/{p}/" in ln for p in ("sim", "models", "controllers", "filters"))]
    pick = proj[0] if proj else (lines[0] if lines else "?")
    if pick.startswith('File "'):
        path, _, rest = pick[6:].partition('"')
        pick = f"{_short(path)}{rest.replace(', line ', ':').replace(' in ', ' (')})" if rest else _short(path)
    return pick


def violations(outcome: Outcome, e: Expect) -> list[str]:
    """Every rule of the contract that ``outcome`` broke (empty list: it held)."""
    v: list[str] = []
    text = outcome.stdout + outcome.stderr
    if outcome.timed_out:
        v.append(f"timeout: still running after {e.time_bound:g} s, in {hang_site(outcome)}")
    if outcome.exception:
        v.append(f"traceback: {where_raised(outcome)}: {outcome.exception.get('message', '')[:200]}")
    elif "Traceback (most recent call last)" in text:
        v.append("traceback printed")
    if any(line.strip() == PWNED for line in outcome.stdout.splitlines()):  # print()'s own line
        v.append("a YAML python tag was executed")
    if outcome.orphans:
        v.append(f"orphan processes after exit: {outcome.orphans}")
    code = outcome.code
    if outcome.timed_out or outcome.exception:
        return v
    if code < 0:
        return v + [f"killed by signal {-code}"]
    if code == 3:
        return v + [f"internal error (exit 3): {outcome.stderr.strip()[:300]}"]
    if code not in (0, 1, 2):
        return v + [f"exit code {code}"]
    if outcome.elapsed > e.time_bound:
        v.append(f"took {outcome.elapsed:.1f} s > {e.time_bound:g} s")
    if code == 2:
        lines = outcome.stderr.splitlines()
        if len(lines) != 1:
            v.append(f"exit 2 with {len(lines)} lines on stderr")
        if not outcome.stderr.startswith("losim: "):
            v.append("exit 2 without the 'losim: ' line")
        if lines and len(lines[0]) > MAX_LINE:
            v.append(f"exit 2 with a {len(lines[0])}-character line (more than a short excerpt)")
        if e.out is not None and e.out.exists():
            v.append("exit 2 but the output folder was created")
        if e.out is not None and e.out.parent.is_dir():
            hidden = [p.name for p in e.out.parent.iterdir() if p.name.startswith(f".{e.out.name}")]
            if hidden:
                v.append(f"exit 2 left hidden folders {hidden}")
        new = _new_entries(e)
        if new:
            v.append(f"exit 2 but wrote {new} in the working folder")
        return v
    if code == 1 and e.command not in SIMULATING:
        return v + [f"exit 1 from '{e.command}', which cannot diverge"]
    if code == 0 and any(s in text for s in MUJOCO_UNSTABLE):
        v.append("exit 0 although MuJoCo reported the simulation unstable")
    if code == 0 and e.command == "validate" and ": ok (" not in outcome.stdout:
        v.append("validate exit 0 without its 'ok' line")
    v += _outputs(e, code)
    new = _new_entries(e)
    if new:
        v.append(f"wrote {new} outside the output folder")
    if e.out is not None and e.out.parent.is_dir():
        hidden = [p.name for p in e.out.parent.iterdir() if p.name.startswith(f".{e.out.name}.")]
        if hidden:
            v.append(f"hidden leftovers beside the output folder: {hidden}")
    return v
