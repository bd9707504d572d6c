"""The rate-command prefilter block: compiled face against scipy's lfilter (independent
oracle of R_f(z) = (1 - p) z / (z - p)), linear face against the same closed form, and the
scenario's refusals."""

from __future__ import annotations

import math

import control
import numba as nb
import numpy as np
import pytest
import scipy.signal

from controllers.blocks.prefilter import PrefilterParams, prefilter_block, step
from models.base.errors import ScenarioError
from sim.core.resolve import resolve
from sim.core.scenario import load_scenario

FS = 1000.0


@nb.njit(cache=True)
def _run(P, S, x):  # pragma: no cover - compiled
    out = np.empty_like(x)
    for k in range(x.shape[0]):
        for a in range(2):
            out[k, a] = step(P, S, 0, a, 0, 0, x[k, a])
    return out


def test_compiled_face_is_the_first_order_lowpass() -> None:
    blk = prefilter_block(PrefilterParams(cutoff_hz=7.0), FS)
    p = math.exp(-2 * math.pi * 7.0 / FS)
    x = np.random.default_rng(3).standard_normal((500, 2))
    got = _run(np.ascontiguousarray(blk.kernel.values), np.zeros((1, 2, 1)), x)
    want = scipy.signal.lfilter([1 - p], [1.0, -p], x, axis=0)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-13)


def test_linear_face_is_the_same_filter() -> None:
    blk = prefilter_block(PrefilterParams(cutoff_hz=7.0), FS)
    p = math.exp(-2 * math.pi * 7.0 / FS)
    z = np.exp(2j * np.pi * np.array([0.0, 1.0, 30.0, 400.0]) / FS)
    face = blk.linear(0)
    got = np.array([complex(control.ss2tf(face)(zz)) for zz in z])
    np.testing.assert_allclose(got, (1 - p) * z / (z - p), rtol=1e-12)
    assert face.input_labels == ["r"] and face.output_labels == ["r"]


def test_in_the_loop_model_and_refusals() -> None:
    path = "scenarios/paper_rate_noise.yaml"
    b = resolve(load_scenario(path, ["blocks={prefilter: {cutoff_hz: 8}}"]), path)
    assert [blk.name for blk in b.blocks] == ["gyro", "denoiser", "prefilter", "pi", "amplifier"]
    # the command channel of the loop now carries the prefilter: its DC gain is still 1 and it
    # is slower than the loop without it at the loop's bandwidth
    plain = resolve(load_scenario(path), path)
    f = 20.0
    z = np.exp(2j * np.pi * f / plain.scenario.control_hz)
    with_pf = abs(complex(control.ss2tf(b.loops["elevation"].closed_loop()["command"])(z)))
    without = abs(complex(control.ss2tf(plain.loops["elevation"].closed_loop()["command"])(z)))
    pf = abs((1 - math.exp(-2 * math.pi * 8 / 1000)) * z / (z - math.exp(-2 * math.pi * 8 / 1000)))
    assert with_pf == pytest.approx(without * pf, rel=1e-9)
    with pytest.raises(ScenarioError, match="blocks.prefilter.cutoff_hz"):
        resolve(load_scenario(path, ["blocks={prefilter: {cutoff_hz: -1}}"]), path)
    with pytest.raises(
        ScenarioError, match=r"blocks\.prefilter\.cutoff_hz: 600 Hz is not below half the control rate \(500 Hz\)"
    ):
        resolve(load_scenario(path, ["blocks={prefilter: {cutoff_hz: 600}}"]), path)
    with pytest.raises(ScenarioError, match="unknown block .nope.; known: prefilter"):
        resolve(load_scenario(path, ["blocks={nope: {}}"]), path)
