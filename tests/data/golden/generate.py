"""Record the simulated metrics of every shipped scenario (2 seeds, 4 s, no recording) at full precision,
plus variants that exercise every loop path (LTI, drive-aware, Python-stepped denoiser, current amplifier).

    python tests/data/golden/generate.py OUT [--keep-unmoved]

``--keep-unmoved``: a case whose every metric is within the test's 1e-9 relative of the stored
``tests/data/golden/metrics.json`` keeps its stored record (a commit that moves some numbers on
purpose re-records only those)."""

import json
import math
import sys
from pathlib import Path

from sim.output.run_report import run_scenario

VARIANTS = {
    "quickstart+lowpass": ("quickstart", ["denoiser.name=lowpass", "denoiser.params={cutoff_hz: 300}"]),
    "quickstart+wavelet-causal": ("quickstart", ["denoiser.name=wavelet-causal"]),
    "compare_paper+kalman-colored": (
        "compare_paper",
        ["denoiser.name=kalman-colored", "denoiser.params={from_plant: true, disturbance_torque_nm_rthz: 1.0e-4}"],
    ),
    "compare_paper+notch": (
        "compare_paper",
        ["denoiser.name=notch", "denoiser.params={frequency_hz: 200, width_hz: 40}"],
    ),
    "quickstart+current": ("quickstart", ["motor.amplifier.mode=current", "motor.amplifier.current_limit_a=2.0"]),
}
cases = {f.stem: (f.stem, []) for f in sorted(Path("scenarios").glob("*.yaml"))} | VARIANTS
out = {}
for key, (stem, extra) in cases.items():
    f = Path("scenarios") / f"{stem}.yaml"
    built, res, runs = run_scenario(f, ["duration_s=4", "output.recording=false"] + extra, n_seeds=2, full_record=False)
    rows = []
    for r in runs:
        rows.append(
            {
                "seed": r["seed"],
                "status": r["status"],
                "axes": {a: {k: v for k, v in m.items() if k != "predicted"} for a, m in r["axes"].items()},
            }
        )
    out[key] = {"scenario": stem, "sets": extra, "runs": rows}
    print(key, [r["status"] for r in runs], file=sys.stderr)


def _moved(old: dict, new: dict) -> bool:
    for ro, rn in zip(old["runs"], new["runs"], strict=True):
        if ro["seed"] != rn["seed"] or ro["status"] != rn["status"] or ro["axes"].keys() != rn["axes"].keys():
            return True
        for axis, metrics in ro["axes"].items():
            if metrics.keys() != rn["axes"][axis].keys():
                return True
            if any(not math.isclose(v, rn["axes"][axis][k], rel_tol=1e-9, abs_tol=0.0) for k, v in metrics.items()):
                return True
    return False


if "--keep-unmoved" in sys.argv[2:]:
    stored = json.loads((Path(__file__).parent / "metrics.json").read_text())
    for key in out:
        if key in stored and not _moved(stored[key], out[key]):
            out[key] = stored[key]
        else:
            print(key, "re-recorded", file=sys.stderr)
Path(sys.argv[1]).write_text(json.dumps(out, indent=1) + "\n")
