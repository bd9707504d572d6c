"""Streaming changes no number: every shipped scenario (short), run in chunks of 32 ticks and
groups of one seed, against the same run in one chunk and one group (``sim.core.runner``).

Every metric of every run: the sums over ticks bit for bit, the variance-based ones to 1e-12
(np.var's two passes are merged chunk by chunk; in one chunk they are exact, which is what
``tests/oracle/test_golden.py`` checks against the recorded numbers); the status and the
whole record (``keep=True``) bit for bit; the LOS-error PSD to 1e-12 of its peak.
"""

from __future__ import annotations

import numpy as np
import pytest

from sim.core.resolve import resolve
from sim.core.runner import simulate
from sim.core.scenario import load_scenario
from tests.paths import ROOT
from tests.unit.sim.core.test_metrics_stream import EXACT, VARIANCES

pytestmark = pytest.mark.slow

#: The shipped scenarios, and the Python-stepped denoiser's loop (the kernel in two parts).
CASES = {f.stem: (f.stem, []) for f in sorted((ROOT / "scenarios").glob("*.yaml"))} | {
    "quickstart+wavelet-causal": ("quickstart", ["denoiser.name=wavelet-causal"]),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_tiny_chunks_give_the_numbers_of_one_chunk(case: str) -> None:
    stem, sets = CASES[case]
    path = ROOT / "scenarios" / f"{stem}.yaml"
    scn0 = load_scenario(path, ["output.recording=false", *sets])
    mt = scn0.metrics
    dur = mt.warmup_s + 1.3 * mt.window_s + 0.05  # the shortest run with whole metrics, and a part window
    built = resolve(load_scenario(path, [f"duration_s={dur:.4f}", "output.recording=false", *sets]), path)
    seeds = [built.scenario.seed, built.scenario.seed + 1]
    n = built.scenario.n_ticks
    whole = simulate(built, seeds, psd=True, chunk=-(-n // 32) * 32, group=2)
    tiny = simulate(built, seeds, psd=True, chunk=32, group=1)
    assert np.array_equal(tiny.status, whole.status) and tiny.n_done == whole.n_done
    assert (whole.status < 0).all(), whole.reasons
    assert np.array_equal(tiny.rec, whole.rec) and np.array_equal(tiny.gyro_err, whole.gyro_err)
    assert set(tiny.metrics) == set(EXACT) | set(VARIANCES)
    for k in EXACT:
        assert np.array_equal(tiny.metrics[k], whole.metrics[k]), k
    for k in VARIANCES:
        np.testing.assert_allclose(tiny.metrics[k], whole.metrics[k], rtol=1e-12, atol=0, err_msg=k)
    assert tiny.psd.n_runs == whole.psd.n_runs == 2
    np.testing.assert_allclose(tiny.psd.total, whole.psd.total, rtol=0, atol=1e-12 * whole.psd.total.max())
