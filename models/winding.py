"""The motor winding integrated exactly per physics step, inside MuJoCo (issue 10, item 3).

MuJoCo 4.0.1's ``dcmotor`` integrates the winding current ``L di/dt = V - R i - K w`` by
one explicit step per physics step and computes the force from the updated current, so at
4 kHz physics the simulated loop was 1.2-2.2 % off its exact-ZOH continuous model
(``controllers.linear_loop``), closing only as ``1/physics_hz``.  Here the current is a
three-slot activation of a ``<general dyntype="user">`` actuator whose dynamics are a C
callback (``models/_winding/winding_cb.c``, installed as MuJoCo's ``mjcb_act_dyn``) that
integrates it exactly over each step with the voltage held and the joint rate ramped
(docs/integration.md, eqs. W1-W2):

    ibar = q i0 + (1 - q) u0 - (K / R) g  (w1 - w0)        (W1, the force is K ibar)
    i1   = E i0 + s u0       - (K / R) g2 (w1 - w0)        (W2)

with ``x = h R / L``, ``E = exp(-x)``, ``s = 1 - E``, ``q = s / x``, ``g = 1/2 - (1-q)/x``,
``g2 = 1 - q`` and ``u0 = (V - K w0) / R``.  The dcmotor's semantics are kept: the same
``K = sqrt(Kt Ke)`` for torque and back-EMF, the joint's viscous damping, the voltage
clamped to ``ctrlrange`` (the supply); a current amplifier keeps the algebraic dcmotor
(no winding dynamics to integrate).

The callback is compiled on first use with the system C compiler (``$CC``, else ``cc``,
``gcc`` or ``clang``) against the headers of the installed mujoco wheel, into the user
cache (``$XDG_CACHE_HOME/losim/winding``, else ``~/.cache/losim/winding``), named by a hash
of the source, the mujoco version and the machine; it is written to a temporary name and
renamed, so processes building at once each end with a whole library.  It is loaded by
:mod:`ctypes` and installed with ``mujoco.set_mjcb_act_dyn`` (a raw C function pointer:
no Python and no GIL per call, safe from the threads of the MuJoCo batch, ``sim.core.cbatch``).  No C compiler:
:class:`WindingBuildError`, which the scenario resolution reports as a one-line error
(exit 2).  ``python -m models.winding`` builds it ahead (``make``'s install step does).
"""

from __future__ import annotations

import ctypes
import hashlib
import math
import os
import platform
import shlex
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import mujoco

__all__ = [
    "SOURCE",
    "TAG",
    "WindingBuildError",
    "ramp_coefficients",
    "actuator_xml",
    "library_path",
    "ensure_installed",
]

#: The C source of the callback.
SOURCE: Path = Path(__file__).parent / "_winding" / "winding_cb.c"
#: ``dynprm[0]`` of the actuators the callback integrates (any other user actuator is left alone).
TAG = 7777

_state: dict[str, object] = {}  # "lib", "fn": kept alive for the process


class WindingBuildError(RuntimeError):
    """The winding callback cannot be built or installed (no C compiler, compile error)."""


def ramp_coefficients(resistance_ohm: float, inductance_h: float, h: float) -> tuple[float, float, float, float, float]:
    """``(E, s, q, g, g2)`` of eqs. W1-W2 for a physics step ``h``.

    ``x = h R / L``; ``E = exp(-x)``, ``s = 1 - E``, ``q = s / x`` (the mean of the
    exponential over the step), ``g = 1/2 - (1 - q)/x`` and ``g2 = 1 - q`` (the weights of
    the rate ramp ``w1 - w0`` in the mean and in the end current).  Series below ``x = 1e-2``
    (``g = x/6 - x^2/24 + x^3/120``), where the closed form cancels; ``L = 0`` (no winding
    dynamics) is the limit ``E = 0, s = 1, q = 0, g = 1/2, g2 = 1``: the current follows
    ``(V - K w)/R``, its mean over the step at the mean rate.
    """
    if inductance_h <= 0.0:
        return 0.0, 1.0, 0.0, 0.5, 1.0
    x = h * resistance_ohm / inductance_h
    s = -math.expm1(-x)
    e = 1.0 - s
    if x < 1e-2:
        phi = 0.5 - x / 6.0 + x * x / 24.0 - x**3 / 120.0 + x**4 / 720.0  # (x - s) / x^2
    else:
        phi = (x - s) / (x * x)
    q = 1.0 - x * phi
    return e, s, q, 0.5 - phi, x * phi


def actuator_xml(
    name: str, joint: str, *, k: float, resistance_ohm: float, inductance_h: float, physics_hz: float, supply_v: float
) -> str:
    """The ``<general>`` element of a voltage-driven motor with the exact winding.

    ``k`` is the motor constant ``sqrt(Kt Ke)`` (``models.gimbal.MotorParams.k``, as the
    dcmotor's).  ``dynprm = [TAG, E, s, q, g, g2, K, R, h, 0]`` (:func:`ramp_coefficients`),
    gain ``K``, affine bias ``-(K^2 g / R) w`` (the implicit part of eq. W1), control = the
    terminal voltage clamped to ``+-supply_v``.
    """
    h = 1.0 / physics_hz
    r = resistance_ohm
    e, s, q, g, g2 = ramp_coefficients(r, inductance_h, h)
    prm = " ".join(f"{v:.17g}" for v in (TAG, e, s, q, g, g2, k, r, h, 0.0))
    return (
        f'<general name="{name}" joint="{joint}" dyntype="user" actdim="3" actearly="true" dynprm="{prm}" '
        f'gaintype="fixed" gainprm="{k:.17g}" biastype="affine" biasprm="0 0 {-k * k * g / r:.17g}" '
        f'ctrllimited="true" ctrlrange="{-supply_v:.12g} {supply_v:.12g}"/>'
    )


# ------------------------------------------------------------------------ the library


def _cache_dir() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "losim" / "winding"


def _compiler() -> list[str]:
    cc = os.environ.get("CC")
    if cc:
        return shlex.split(cc)
    for name in ("cc", "gcc", "clang"):
        path = shutil.which(name)
        if path:
            return [path]
    raise WindingBuildError(
        "the exact motor-winding model needs a C compiler to build models/_winding/winding_cb.c "
        "and none was found (set CC, or install gcc; README, Install)"
    )


def library_path() -> Path:
    """The compiled callback, built into the user cache if it is not there yet."""
    include = Path(mujoco.__file__).parent / "include"
    src = SOURCE.read_bytes()
    # named by what the library is made from, not by the compiler that made it: a library
    # built ahead (``make``) is found without a compiler on the PATH
    key = hashlib.sha256(b"\0".join([src, mujoco.__version__.encode(), platform.machine().encode()])).hexdigest()[:20]
    out = _cache_dir() / f"winding_cb-{key}.so"
    if out.is_file():
        return out
    cc = _compiler()
    for d in (out.parent, Path(tempfile.gettempdir()) / f"losim-winding-{os.getuid()}"):
        try:
            d.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(prefix=f".winding_cb-{key}-", suffix=".so", dir=d)
            os.close(fd)
        except OSError:
            continue
        final = d / out.name
        cmd = [*cc, "-O2", "-shared", "-fPIC", "-I", str(include), "-o", tmp, str(SOURCE)]
        try:
            res = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
        except (OSError, subprocess.TimeoutExpired) as exc:
            os.unlink(tmp)
            raise WindingBuildError(f"the C compiler {cc[0]} could not run ({exc})") from None
        if res.returncode != 0:
            os.unlink(tmp)
            first = next((ln for ln in res.stderr.splitlines() if "error" in ln), res.stderr.strip()[:300])
            raise WindingBuildError(f"building models/_winding/winding_cb.c failed: {first}")
        os.chmod(tmp, 0o644)
        os.replace(tmp, final)  # atomic: another process building at once gets a whole file too
        return final
    raise WindingBuildError(f"no writable cache folder for the winding callback ({out.parent})")


def ensure_installed() -> None:
    """Build (once), load and install the callback as ``mjcb_act_dyn``; idempotent.

    Raises
    ------
    WindingBuildError
        No C compiler, a failed build, or another ``mjcb_act_dyn`` already installed in
        this process (losim's actuators would then produce no force).
    """
    fn = _state.get("fn")
    if fn is None:
        lib = ctypes.CDLL(str(library_path()))
        lib.losim_winding_ptr.restype = ctypes.c_void_p
        proto = ctypes.CFUNCTYPE(ctypes.c_double, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int)
        fn = proto(lib.losim_winding_ptr())
        _state.update(lib=lib, fn=fn)
    cur = mujoco.get_mjcb_act_dyn()
    if cur is fn:
        return
    if cur is not None:
        raise WindingBuildError(
            "another mjcb_act_dyn callback is installed in this process: losim's motor winding needs its own"
        )
    mujoco.set_mjcb_act_dyn(fn)


if __name__ == "__main__":  # python -m models.winding: build ahead of the first run
    try:
        print(library_path())
    except WindingBuildError as exc:
        print(f"losim: {exc}", file=sys.stderr)
        sys.exit(2)
