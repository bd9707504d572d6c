"""Sine-sweep identification of an in-loop denoiser reproduces an LTI denoiser's own
transfer function and the linear model's margins (the check on the procedure that gives
the non-LTI denoisers their margins)."""

from __future__ import annotations

import numpy as np
import pytest

from sim.core.resolve import resolve
from sim.core.scenario import load_scenario
from sim.core.trace import AXES
from sim.studies.compare import pinned_gains
from sim.studies.identify import identify_denoiser

P = "scenarios/compare_paper.yaml"


@pytest.mark.slow
def test_identified_lowpass_matches_its_transfer_function() -> None:
    pins = pinned_gains(resolve(load_scenario(P), P))
    b = resolve(load_scenario(P, pins + ["denoiser.name=lowpass", "denoiser.params={cutoff_hz: 100}"]), P)
    got = identify_denoiser(b, [1, 2])
    den = b.new_denoiser()
    for a, axis in enumerate(AXES):
        f = got[axis]["f_hz"]
        h = den.transfer_function(a)(np.exp(2j * np.pi * f / b.scenario.control_hz))
        # above ~100 Hz the loop attenuates the command lines below the gyro noise
        band = f <= 100
        assert np.allclose(20 * np.log10(np.abs(got[axis]["D"] / h))[band], 0, atol=0.2)
        assert np.allclose(np.degrees(np.angle(got[axis]["D"] / h))[band], 0, atol=2.0)
        rep = b.reports[axis]
        assert got[axis]["phase_margin_deg"] == pytest.approx(rep.phase_margin_deg, abs=1.0)
        assert got[axis]["crossover_hz"] == pytest.approx(rep.crossover_hz, rel=0.02)
        assert got[axis]["bandwidth_hz"] == pytest.approx(rep.bandwidth_hz, rel=0.03)
