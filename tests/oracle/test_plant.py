"""The MuJoCo plant against independent figures: inertias, base tracking, structural mode."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

from models.base_motion import base_motion
from models.gimbal import mass_matrix_diag
from sim.core.resolve import SENSOR_OFFSETS, resolve
from sim.core.runner import simulate
from sim.core.scenario import load_scenario

VV = "scenarios/vehicle_vibration.yaml"


@pytest.mark.parametrize("el", [0.0, 30.0, -45.0])
def test_joint_inertia_matches_parallel_axis_theorem(el: float) -> None:
    """MuJoCo's joint-space inertia (mj_fullM) equals the analytic axis inertias that the
    linear model uses (payload tilted by the elevation, imbalance offset, armature)."""
    scn = load_scenario(VV, ["gimbal.structural_mode=null", f"gimbal.elevation_deg={el}"])
    b = resolve(scn, VV)
    diag = mass_matrix_diag(b.xml)
    m = b.model
    for axis in ("azimuth", "elevation"):
        dof = m.joint(axis).dofadr[0]
        assert diag[dof] == pytest.approx(b.loops[axis].plant.inertia_kgm2, rel=1e-9)


def test_base_follows_its_prescribed_motion() -> None:
    """The vehicle's rate follows the commanded base motion whatever the gimbal does: the
    rate one tick after a command (ZOH) is within 1 % RMS of it."""
    scn = load_scenario(VV, ["duration_s=3.5"])
    b = resolve(scn, VV)
    res = simulate(b, [11], full_record=True)
    bm = base_motion(scn.disturbance, [11], scn.n_ticks, scn.control_hz, Path("scenarios"), None)
    o = res.built.layout.n_rec_base + SENSOR_OFFSETS["base_gyro"]
    got = res.rec[1:, 0, o : o + 3]
    want = bm.rate_rad_s[:-1, 0, :]
    rel = np.sqrt(np.mean((got - want) ** 2, axis=0)) / np.sqrt(np.mean(want**2, axis=0))
    assert np.all(rel < 0.01), rel


def test_vehicle_does_not_sag() -> None:
    """The vehicle's weight is compensated (gravcomp), so with no linear vibration it does
    not sink on its z servo (only the 5 kg gimbal loads it: ~25 um/s with kv = 2e6)."""
    qs = "scenarios/quickstart.yaml"
    res = simulate(resolve(load_scenario(qs, ["duration_s=3"]), qs), [1], full_record=True)
    p = res.built.layout.n_rec_base + SENSOR_OFFSETS["base_pos"]
    zs = res.rec[:, 0, p + 2]
    assert abs(zs[-1] - zs[0]) < 2e-4


def test_structural_mode_frequency_in_mujoco() -> None:
    """The compliant elevation drive of the MJCF resonates at the configured frequency and
    damping: eigenvalues of MuJoCo's own linearisation (mjd_transitionFD) at rest, with an
    ideal current amplifier so the motor adds no back-EMF damping."""
    scn = load_scenario(
        VV,
        [
            "motor.amplifier.mode=current",
            "motor.amplifier.current_limit_a=40",
            "gimbal.friction.elevation.viscous_nms_per_rad=0",
            "gimbal.friction.elevation.coulomb_nm=0",
            "gimbal.cable_stiffness_nm_per_rad.elevation=0",
            "gimbal.gravity=false",
            "controller.closed_loop=null",
            "controller.gains={azimuth: {kp: 1, ki: 0}, elevation: {kp: 1, ki: 0}}",
        ],
    )
    b = resolve(scn, VV)
    m = b.model
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    nx = 2 * m.nv + m.na
    a = np.zeros((nx, nx))
    mujoco.mjd_transitionFD(m, d, 1e-7, True, a, None, None, None)
    s = np.log(np.linalg.eigvals(a).astype(complex)) / m.opt.timestep
    osc = s[np.abs(s.imag) > 2 * np.pi * 50]
    f = np.abs(osc) / (2 * np.pi)
    zeta = -osc.real / np.abs(osc)
    i = np.argmin(np.abs(f - 140))
    assert f[i] == pytest.approx(140, rel=0.01)
    assert zeta[i] == pytest.approx(0.03, abs=0.005)


@pytest.mark.parametrize("physics_hz", [2000, 8000])
def test_coulomb_friction_sticks_and_slips(physics_hz: int) -> None:
    """Coulomb friction as the scenario states it (models.gimbal.FRICTION_STICK_S): a torque
    below it leaves the joint stuck -- its rate after 50 ms below 1e-3 of what the torque
    would give a free joint (MuJoCo's default soft friction leaked 2 %); a torque of 3 times
    it accelerates the joint at (tau - Fc) / J within 2 %, at either physics rate."""
    qs = "scenarios/quickstart.yaml"
    sets = ["gimbal.gravity=false", "gimbal.imbalance_m=[0,0,0]", "disturbance={}", f"physics_hz={physics_hz}"]
    sets += ["gimbal.cable_stiffness_nm_per_rad={azimuth: 0, elevation: 0}"]
    sets += ["gimbal.friction.elevation={viscous_nms_per_rad: 0, coulomb_nm: 0.01}"]
    b = resolve(load_scenario(qs, sets), qs)
    m = b.model
    dof = m.joint("elevation").dofadr[0]
    j = b.loops["elevation"].plant.inertia_kgm2
    for tau, t_s in ((0.005, 0.05), (0.03, 0.002)):
        d = mujoco.MjData(m)
        d.qfrc_applied[dof] = tau
        for _ in range(round(t_s * physics_hz)):
            mujoco.mj_step(m, d)
        w = d.qvel[dof]
        if tau < 0.01:
            assert abs(w) <= 1e-3 * tau / j * t_s, (w, tau / j * t_s)
        else:
            assert w == pytest.approx((tau - 0.01) / j * t_s, rel=0.02)
