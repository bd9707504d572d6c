"""Issue 9, families 7 and 8 for numbers, loaded files and loop stability, end to end.

Each adversary's case through the command line (a warm process server, forked per job, as
``tests/e2e/test_cli_contract.py``): every one that must be refused is ONE line naming the
file and key, exit 2, nothing left in the working folder, within 5 s; an unstable loop run
on purpose (``controller.allow_unstable``) ends ``unstable_linear``, exit 1, never ``ok``.
"""

from __future__ import annotations

import gzip
import json
import re

import numpy as np
import pytest

from tests.e2e.test_cli_contract import REFUSAL_S, Refusal, _s, _serve
from tests.paths import DATA

M = str(DATA / "scenarios" / "minimal.yaml")
UNSTABLE = "controller={gains: {azimuth: {kp: 600, ki: 0}, elevation: {kp: 600, ki: 0}}}"

CASES = [
    # the bound on every number: a tuple element, an integer (was exit 3, OverflowError)
    Refusal("tuple-1e300", ("validate", M, *_s("gimbal.imbalance_m=[0,1e300,0]")), f"{M}: gimbal.imbalance_m.1: ",
            "outside the sane range"),
    Refusal("coulomb-1e50-run", ("run", M, *_s("gimbal.friction.azimuth.coulomb_nm=1e50"), "--out", "out"),
            f"{M}: gimbal.friction.azimuth.coulomb_nm: ", r"1e\+50 is outside the sane range"),
    Refusal("int-seed", ("validate", M, *_s("seed=" + "1" + "0" * 50)), f"{M}: seed: ", r"1e\+50 .*an integer"),
    # loaded files: one line naming the file and the key (were exit 3, or 48 s then exit 3)
    Refusal("model-latin1", ("validate", M, *_s("gimbal.model_file={F}/latin1.xml")),
            "{F}/latin1.xml: gimbal.model_file: ", r"not UTF-8 text \(byte 0xe9"),
    Refusal("model-3gb", ("run", M, *_s("gimbal.model_file={F}/big.xml"), "--out", "out"),
            "{F}/big.xml: gimbal.model_file: ", r"GiB; at most 1 MiB of MJCF model text"),
    Refusal("model-broken", ("validate", M, *_s("gimbal.model_file={F}/broken.xml")),
            "{F}/broken.xml: gimbal.model_file: ", "MJCF does not compile"),
    # validate reads the profile CSV as run does (a bad one passed validate)
    Refusal("profile-short-validate", ("validate", M, *_s("disturbance.base_rate.profile_csv="
            "{file: {F}/short.csv.gz, columns: {roll: roll_dps}}")),
            "{F}/short.csv.gz: disturbance.base_rate.profile_csv.file: ", "covers 1 s but the run needs"),
    Refusal("profile-latin1-validate", ("validate", M, *_s("disturbance.base_rate.profile_csv="
            "{file: {F}/latin1.xml, columns: {roll: roll_dps}}")),
            "{F}/latin1.xml: disturbance.base_rate.profile_csv.file: ", "not UTF-8"),
    # gyro records and --sample-hz (were exit 3: infs/NaNs, math domain error, LinAlgError)
    Refusal("fit-tiny", ("fit-gyro", "{F}/tiny.csv", "--column", "gyro_x_dps", "--sample-hz", "100", "--out", "o"),
            "{F}/tiny.csv: --column: ", "too small to fit"),
    Refusal("denoise-tiny", ("denoise", "{F}/tiny.csv", "--column", "gyro_x_dps", "--sample-hz", "100", "--out", "o"),
            "{F}/tiny.csv: --column: ", "too small to fit"),
    Refusal("fit-rate-1e300", ("fit-gyro", "{F}/notime.csv", "--column", "gyro_x_dps", "--sample-hz", "1e300"),
            "fit-gyro: --sample-hz: ", "outside the sane range"),
    Refusal("denoise-rate-1e-300", ("denoise", "{F}/notime.csv", "--column", "gyro_x_dps", "--sample-hz", "1e-300"),
            "denoise: --sample-hz: ", "outside the sane range"),
    Refusal("denoise-rate-1e12", ("denoise", "{F}/notime.csv", "--column", "gyro_x_dps", "--sample-hz", "1e12",
            "--out", "o"), "{F}/notime.csv: --column: ", r"at --sample-hz 1e\+12 cannot be fitted"),
    # an unstable linear loop is refused up front, naming the key, the pole and the way on
    Refusal("unstable-gains-run", ("run", M, *_s(UNSTABLE), "--out", "out"), f"{M}: controller.gains: ",
            r"elevation loop is UNSTABLE .*pole at s=\+.*Hz.*controller\.allow_unstable: true"),
    Refusal("unstable-pinned-compare", ("compare", M, "--configs", "{F}/cfg.yaml", "--seeds", "2", "--out", "o"),
            "{F}/cfg.yaml: b: controller.gains: ", r"UNSTABLE .*pinned here"),
    Refusal("unstable-pinned-denoisers", ("compare", M, "--denoisers", "none,lowpass:cutoff_hz=2", "--out", "o"),
            f"{M}: lowpass:cutoff_hz=2: controller.gains: ", "UNSTABLE"),
    # frequencies: at most Nyquist, acting within the run
    Refusal("command-sine-1e-9", ("validate", M, *_s("command.sines=[{axis: azimuth, amplitude_dps: 1, "
            "frequency_hz: 1e-9}]")), f"{M}: command.sines.0.frequency_hz: ", r"cycles .*command\.steps"),
    Refusal("psd-above-nyquist", ("validate", M, *_s("disturbance.base_rate.random=[{axis: roll, psd: "
            "[[1, 0.01], [600, 0.01]]}]")), f"{M}: disturbance.base_rate.random.0.psd.1: ", "above half the control"),
    Refusal("lowpass-1e-9-compare", ("compare", M, "--denoisers", "none,lowpass:cutoff_hz=1e-9", "--out", "o"),
            f"{M}: denoiser.params.cutoff_hz: ", "passes nothing"),
]  # fmt: skip


def _fixtures(folder) -> None:
    (folder / "latin1.xml").write_bytes("<mujoco>\n<!-- caf\u00e9 -->\n</mujoco>\n".encode("latin-1"))
    with open(folder / "big.xml", "wb") as fh:
        fh.truncate(3 * 2**30)  # sparse
    (folder / "broken.xml").write_text("<mujoco><worldbody>\n")
    (folder / "short.csv.gz").write_bytes(gzip.compress(b"time_s,roll_dps\n0,1\n1,2\n"))
    (folder / "ok.csv.gz").write_bytes(gzip.compress(b"\xef\xbb\xbftime_s,roll_dps\n0,1\n3,2\n"))
    (folder / "cfg.yaml").write_text('a: []\nb: [denoiser.name=lowpass, "denoiser.params={cutoff_hz: 2}"]\n')
    rng = np.random.default_rng(9)
    x = rng.standard_normal(2000)
    t = np.arange(x.size) / 100.0
    (folder / "tiny.csv").write_text(
        "t_s,gyro_x_dps\n" + "".join(f"{a:.2f},{1e-200 * float(v)!r}\n" for a, v in zip(t, x, strict=True))
    )
    (folder / "notime.csv").write_text("gyro_x_dps\n" + "".join(f"{0.1 * float(v)!r}\n" for v in x))


@pytest.fixture(scope="module")
def served(tmp_path_factory) -> dict:
    """Every job, run once: refusals by id, and the jobs that must run."""
    home = tmp_path_factory.mktemp("home")
    fx = tmp_path_factory.mktemp("fixtures")
    _fixtures(fx)
    jobs, cwds = [], []
    runs = {
        "allow-unstable-run": ("run", M, *_s(UNSTABLE, "controller.allow_unstable=true", "duration_s=1.6",
                                                "output.recording=false"), "--out", "out"),
        "gz-bom-profile-validate": ("validate", M, *_s("disturbance.base_rate.profile_csv="
                                                       "{file: {F}/ok.csv.gz, columns: {roll: roll_dps}}")),
    }  # fmt: skip
    named = [(c.id, c.argv) for c in CASES] + list(runs.items())
    for name, argv in named:
        cwd = tmp_path_factory.mktemp(f"cwd-{name}")
        jobs.append({"argv": [a.replace("{F}", str(fx)) for a in argv], "cwd": str(cwd), "env": {}})
        cwds.append(cwd)
    res = _serve(jobs, home)
    return {"fx": fx, **{name: (*r, cwd) for (name, _), r, cwd in zip(named, res, cwds, strict=True)}}


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_refused_in_one_line(served, case: Refusal) -> None:
    code, wall, out, err, cwd = served[case.id]
    assert "Traceback" not in out + err and code == 2, err
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("losim: " + case.where.replace("{F}", str(served["fx"]))), lines[0]
    assert re.search(case.says, lines[0]), lines[0]
    assert list(cwd.iterdir()) == [], "an output folder was left behind"
    assert wall < REFUSAL_S, f"refused after {wall:.1f} s"


def test_an_allowed_unstable_loop_runs_and_is_never_ok(served) -> None:
    code, _wall, out, err, cwd = served["allow-unstable-run"]
    assert code == 1, err
    doc = json.loads((cwd / "out" / "metrics.json").read_text())
    assert doc["status"] == "unstable_linear" and "elevation: pole at s=+" in doc["reason"]
    assert doc["axes"]["elevation"]["jitter_rms_urad"] > 0  # the run's result is there
    assert "UNSTABLE (linear)" in out and "status unstable_linear" in out


def test_validate_reads_a_gzipped_profile_with_a_bom_as_run_does(served) -> None:
    code, _wall, out, err, _cwd = served["gz-bom-profile-validate"]
    assert code == 0 and err == "" and ": ok (" in out
