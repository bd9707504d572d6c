"""The fuzz's findings: recorded one JSON line per failing case, reported deduplicated.

``LOSIM_FUZZ_FINDINGS=FILE`` makes the fuzz tests append every case that breaks the
contract to FILE (its target, argv, the mutation notes, the inputs, the outcome and the
broken rules); ``LOSIM_FUZZ_KEEP_GOING=1`` makes them go on after a failure (each test
still fails at its end).  ``python -m tests.fuzz.findings FILE`` prints the distinct
failures: one per exception type and location (a traceback), per hang site (a timeout),
or per rule broken (digits folded), with the smallest input that showed it.
"""

from __future__ import annotations

import base64
import json
import os
import re
import sys
from collections import defaultdict
from pathlib import Path

from tests.fuzz.contract import hang_site, where_raised
from tests.fuzz.runner import Outcome

FINDINGS_ENV = "LOSIM_FUZZ_FINDINGS"
LOG_ENV = "LOSIM_FUZZ_LOG"
KEEP_GOING = os.environ.get("LOSIM_FUZZ_KEEP_GOING", "") not in ("", "0")


def signature(target: str, violation: str, outcome: Outcome | dict) -> str:
    """What makes two failures the same: the target and the rule (or where it was raised)."""
    o = outcome if isinstance(outcome, dict) else outcome.__dict__
    if violation.startswith("traceback: ") and o.get("exception"):
        return f"{target}: traceback {where_raised(Outcome(**o))}"
    if violation.startswith("timeout"):
        return f"{target}: timeout in {hang_site(Outcome(**o))}"
    if violation.startswith("accepted: duplicate key"):
        return f"{target}: accepted: duplicate key"
    if violation.startswith("accepted: "):  # accepted: KEY: WHY -> the loader's rule, whatever the key
        return f"{target}: accepted: {violation.split(': ', 2)[-1]}"
    rule = violation.split(":")[0] if "(exit 3)" in violation else violation
    rule = re.sub(r"'[^']*'|\[[^\]]*\]|\d+\.\d+|\d{2,}", "#", rule)
    return f"{target}: {rule[:120]}"


def record(target: str, inputs: dict[str, bytes], notes: list[str], outcome: Outcome, broken: list[str]) -> None:
    """Append the failing case to ``$LOSIM_FUZZ_FINDINGS`` (when set)."""
    path = os.environ.get(FINDINGS_ENV)
    if not path:
        return
    doc = {
        "target": target,
        "argv": outcome.argv,
        "notes": notes,
        "inputs": {k: base64.b64encode(v).decode() for k, v in inputs.items()},
        "outcome": outcome.__dict__,
        "violations": broken,
    }
    with open(path, "a", encoding="utf-8") as fh:
        fh.write(json.dumps(doc) + "\n")


def log(target: str, notes: list[str], outcome: Outcome, broken: list[str]) -> None:
    """One line per case (target, exit code, time, last stderr line) to ``$LOSIM_FUZZ_LOG``."""
    path = os.environ.get(LOG_ENV)
    if not path:
        return
    err = outcome.stderr.strip().splitlines()
    doc = {"target": target, "code": outcome.code, "elapsed": round(outcome.elapsed, 3), "notes": notes,
           "stderr": err[-1][:300] if err else "", "broken": broken}  # fmt: skip
    with open(path, "a", encoding="utf-8") as fh:
        fh.write(json.dumps(doc) + "\n")


def distinct(path: Path) -> dict[str, list[dict]]:
    """The recorded cases grouped by :func:`signature`, smallest input first."""
    groups: dict[str, list[dict]] = defaultdict(list)
    for line in Path(path).read_text(encoding="utf-8").splitlines():
        doc = json.loads(line)
        for v in doc["violations"]:
            groups[signature(doc["target"], v, doc["outcome"])].append(doc | {"violation": v})
    for docs in groups.values():
        docs.sort(key=lambda d: (len(d["notes"]), sum(len(x) for x in d["inputs"].values())))
    return dict(sorted(groups.items()))


def report(path: Path) -> str:
    """Markdown: each distinct failure with its count and smallest case."""
    out = []
    for sig, docs in distinct(path).items():
        d = docs[0]
        o = d["outcome"]
        out.append(f"### {sig}\n")
        out.append(f"- seen {len(docs)}x; e.g. `losim {' '.join(d['argv'])[:300]}`")
        out.append(f"- mutations: {'; '.join(d['notes'])[:600]}")
        out.append(f"- outcome: exit {o['code']} after {o['elapsed']:.1f} s; {d['violation'][:300]}")
        err = o["stderr"].strip().splitlines()
        if err:
            out.append(f"- stderr (last line): `{err[-1][:300]}`")
        out.append("")
    return "\n".join(out)


def decode_inputs(doc: dict) -> dict[str, bytes]:
    return {k: base64.b64decode(v) for k, v in doc["inputs"].items()}


if __name__ == "__main__":
    print(report(Path(sys.argv[1])))
