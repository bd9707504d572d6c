"""Record the simulated metrics of every shipped scenario (2 seeds, 4 s, no recording) at full precision,
plus variants that exercise every loop path (LTI, drive-aware, Python-stepped denoiser, current amplifier)."""

import json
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
Path(sys.argv[1]).write_text(json.dumps(out, indent=1) + "\n")
