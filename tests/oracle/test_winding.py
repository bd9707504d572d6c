"""The motor winding integrated exactly per physics step (models/winding.py, issue 10 item 3).

* the MuJoCo tick map (identified by finite differences, the callback included) against the
  exact-ZOH continuous plant: the loop's white-noise rate ratio within 1e-4 relative at 1
  and 4 kHz physics (MuJoCo's dcmotor: -5.3 % and -1.45 % on the seed loop);
* a paired run: the seed loop's simulated rate-noise ratio at 1 kHz physics equals the one
  at 16 kHz within 0.05 % (the gyro error is the same sequence, tests/unit/models/
  test_gyro_grid.py); the dcmotor was 5 % apart;
* one joint driven through the actuator against the exact solution of ``L i' = V - R i -
  K w``, ``J w' = K i - b w`` (matrix exponential): the voltage clamp at the supply, the
  back-EMF, the viscous damping (integrated implicitly by MuJoCo: an error of first order
  in the step remains, 0.14 % at 1 kHz); a non-finite control counts as 0 V;
* Python threads and ``mujoco.batch`` threads give the runs computed one at a time, bit for
  bit (the callback is a plain C function, no GIL);
* the build: two processes building into an empty cache at once both get a loadable
  library; no C compiler gives one line and exit 2.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
import threading

import control
import mujoco
import numpy as np
import pytest
import scipy.linalg

from controllers.blocks.compose import compose
from models.winding import actuator_xml, ensure_installed
from sim.core.resolve import resolve
from sim.core.runner import simulate
from sim.core.scenario import load_scenario
from tests.loop_probe import QUIET
from tests.paths import ROOT

AXES = ("azimuth", "elevation")
PAPER = "scenarios/paper_rate_noise.yaml"
VEHICLE = "scenarios/vehicle_vibration.yaml"


def _tick_plant(built, axis: str) -> control.StateSpace:
    """MuJoCo's map over one tick at the nominal pose (mjd_transitionFD over the substeps)
    as a plant with the linear model's outputs (y = w_gyro = the true rate), input drive."""
    m = built.model
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    nx = 2 * m.nv + m.na
    a = np.zeros((nx, nx))
    b = np.zeros((nx, m.nu))
    c = np.zeros((m.nsensordata, nx))
    mujoco.mjd_transitionFD(m, d, 1e-6, 1, a, b, c, None)
    at, bt = np.eye(nx), np.zeros_like(b)
    for _ in range(built.scenario.n_sub):
        at, bt = a @ at, a @ bt + b
    u = m.actuator(f"motor_{axis}").id
    row = m.sensor_adr[m.sensor("rate_true").id] + (2 - AXES.index(axis))
    cw = np.zeros((4, nx))
    cw[0] = cw[1] = c[row]
    return control.ss(at, bt[:, [u]], cw, np.zeros((4, 1)), 1.0 / built.scenario.control_hz)


def _white_ratio(loop, plant: control.StateSpace) -> float:
    """Sum of h[k]^2 of gyro noise -> rate (the loop's white-noise rate ratio)."""
    plant = control.ss(
        plant.A, plant.B, plant.C, plant.D, plant.dt, inputs=["drive"], outputs=loop.plant_d().output_labels
    )
    g = compose(list(loop.blocks), plant, loop.axis, ("r", "n_gyro"), ("y",))[0, 1]
    a, b, c, d = (np.asarray(x, float) for x in (g.A, g.B, g.C, g.D))
    x, tot = b[:, 0].copy(), float(d[0, 0]) ** 2
    for _ in range(20000):
        tot += float(c[0] @ x) ** 2
        x = a @ x
    return tot


@pytest.mark.parametrize("physics_hz", [1000, 4000])
@pytest.mark.parametrize("path", [PAPER, VEHICLE])
def test_tick_map_noise_gain_matches_exact_zoh(path: str, physics_hz: int) -> None:
    built = resolve(load_scenario(path, [*QUIET, f"physics_hz={physics_hz}", "duration_s=1"]), path)
    for axis in AXES:
        loop = built.loops[axis]
        sim = _white_ratio(loop, _tick_plant(built, axis))
        lin = _white_ratio(loop, loop.plant_d())
        assert abs(sim / lin - 1) <= 1e-4, (axis, sim, lin)


def _rate_noise_ratio(physics_hz: int) -> np.ndarray:
    scn = load_scenario(PAPER, ["duration_s=11", f"physics_hz={physics_hz}", "output.recording=false"])
    res = simulate(resolve(scn, PAPER), [1, 2, 3, 4])
    k0 = int(scn.metrics.warmup_s * scn.control_hz)
    w, n = res.signal("w_true")[k0:], res.gyro_err[k0:]
    return (w.var(axis=0) / n.var(axis=0)).mean(axis=0)


@pytest.mark.slow
def test_rate_noise_ratio_does_not_depend_on_the_physics_rate() -> None:
    lo, hi = _rate_noise_ratio(1000), _rate_noise_ratio(16000)
    np.testing.assert_allclose(lo, hi, rtol=5e-4)


def _one_joint(ctrl: float, physics_hz: float, n: int) -> tuple[np.ndarray, dict]:
    p = dict(R=2.0, L=0.004, K=0.05, J=2e-4, b=1e-3, Vs=12.0)
    act = actuator_xml(
        "m", "j", k=p["K"], resistance_ohm=p["R"], inductance_h=p["L"], physics_hz=physics_hz, supply_v=p["Vs"]
    )
    xml = f"""<mujoco><option timestep="{1 / physics_hz!r}" integrator="implicitfast" gravity="0 0 0"/>
      <worldbody><body><joint name="j" type="hinge" axis="0 0 1" damping="{p["b"]}"/>
      <inertial pos="0 0 0" mass="1" diaginertia="{p["J"]} {p["J"]} {p["J"]}"/></body></worldbody>
      <actuator>{act}</actuator><sensor><actuatorfrc name="f" actuator="m"/></sensor></mujoco>"""
    ensure_installed()
    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    d.ctrl[0] = ctrl
    w = np.empty(n)
    for k in range(n):
        mujoco.mj_step(m, d)
        w[k] = d.qvel[0]
    return w, p


def _exact(v: float, p: dict, physics_hz: float, n: int) -> np.ndarray:
    a = np.array([[-p["R"] / p["L"], -p["K"] / p["L"]], [p["K"] / p["J"], -p["b"] / p["J"]]])
    x_inf = -np.linalg.solve(a, np.array([v / p["L"], 0.0]))
    phi = scipy.linalg.expm(a / physics_hz)
    x, out = -x_inf, np.empty(n)
    for k in range(n):
        x = phi @ x
        out[k] = (x + x_inf)[1]
    return out


@pytest.mark.parametrize("physics_hz", [1000.0, 4000.0])
def test_one_joint_against_the_exact_solution(physics_hz: float) -> None:
    n = int(0.8 * physics_hz)  # 9 mechanical time constants
    w, p = _one_joint(100.0, physics_hz, n)  # clamped at the 12 V supply
    ref = _exact(p["Vs"], p, physics_hz, n)
    # what remains is the joint damping's implicit Euler, first order: 0.14 % at 1 kHz,
    # 0.035 % at 4 kHz (MuJoCo's dcmotor: 0.67 %, 0.18 %)
    err = np.max(np.abs(w - ref)) / np.max(np.abs(ref))
    assert err <= 2.0 / physics_hz, err
    # steady state: (K Vs / R) / (b + K^2 / R), back-EMF and viscous damping
    assert w[-1] == pytest.approx(p["K"] * p["Vs"] / p["R"] / (p["b"] + p["K"] ** 2 / p["R"]), rel=1e-3)
    w_neg, _ = _one_joint(-100.0, physics_hz, n)
    np.testing.assert_allclose(w_neg, -w, rtol=1e-12)
    w_nan, _ = _one_joint(float("nan"), physics_hz, 5)
    assert np.all(w_nan == 0.0)


def test_python_threads_and_batch_threads_give_the_serial_runs() -> None:
    path = "scenarios/quickstart.yaml"
    sets = ["duration_s=0.3", "output.recording=false", "metrics.warmup_s=0", "metrics.window_s=0.1"]
    built = resolve(load_scenario(path, sets), path)
    seeds = [1, 2, 3, 4]
    one = [simulate(built, [s], nthread=1).rec for s in seeds]
    batch = simulate(built, seeds, nthread=2).rec
    for i in range(len(seeds)):
        np.testing.assert_array_equal(batch[:, i], one[i][:, 0])
    got: dict[int, np.ndarray] = {}

    def run(s: int) -> None:
        got[s] = simulate(built, [s, s + 1], nthread=2).rec

    threads = [threading.Thread(target=run, args=(s,)) for s in (1, 3)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=120)
    for s in (1, 3):
        np.testing.assert_array_equal(got[s], batch[:, s - 1 : s + 1])


def test_mujoco_batch_threads_call_the_callback() -> None:
    """``mujoco.batch.Batch`` on 2 threads against one MjData per simulation stepped in turn:
    the same states, bit for bit, and the winding does act (the rate follows the voltage)."""
    from mujoco import batch as mjbatch

    path = "scenarios/quickstart.yaml"
    m = resolve(load_scenario(path, ["output.recording=false"]), path).model
    u = np.zeros((4, m.nu))
    u[:, m.actuator("motor_azimuth").id] = [1.0, -2.0, 3.0, 12.0]
    b = mjbatch.Batch(m, 4, nthread=2)
    b.ctrl = u
    b.step(nstep=400)
    for i in range(4):
        d = mujoco.MjData(m)
        d.ctrl[:] = u[i]
        for _ in range(400):
            mujoco.mj_step(m, d)
        np.testing.assert_array_equal(b.qvel[i], d.qvel)
    w = b.qvel[:, m.joint("azimuth").dofadr[0]]
    assert np.all(np.sign(w) == np.sign(u[:, m.actuator("motor_azimuth").id])) and abs(w[3]) > abs(w[0])


def test_concurrent_builds_and_no_compiler(tmp_path) -> None:
    env = {**os.environ, "XDG_CACHE_HOME": str(tmp_path / "cache"), "PYTHONPATH": str(ROOT)}
    env.pop("CC", None)
    cmd = [
        sys.executable,
        "-c",
        "import ctypes, models.winding as w; p = w.library_path(); ctypes.CDLL(str(p)); print(p)",
    ]
    procs = [
        subprocess.Popen(cmd, env=env, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        for _ in range(3)
    ]
    outs = [p.communicate(timeout=120) for p in procs]
    assert all(p.returncode == 0 for p in procs), outs
    paths = {o.strip() for o, _ in outs}
    assert len(paths) == 1 and os.path.isfile(paths.pop())
    built = list((tmp_path / "cache" / "losim" / "winding").iterdir())
    assert len(built) == 1 and built[0].name.startswith("winding_cb-"), built  # no temporary left
    bad = {**env, "XDG_CACHE_HOME": str(tmp_path / "empty"), "CC": str(tmp_path / "no-such-cc")}
    res = subprocess.run(
        [sys.executable, "-m", "sim.cli", "validate", "scenarios/quickstart.yaml"],
        env=bad,
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert res.returncode == 2, (res.stdout, res.stderr)
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "motor.amplifier.mode" in lines[0] and "C compiler" in lines[0], lines
    assert math.isfinite(len(lines))
