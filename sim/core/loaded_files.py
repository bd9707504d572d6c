"""Every file a scenario loads, read and checked once, the same way for every command.

:func:`sim.core.resolve.resolve` calls these before any work, so ``losim validate`` reads
and checks exactly what ``losim run`` (``compare``, ``sweep``, ``analyze``) would, through
the same code: a problem is one line naming the key and the file, exit code 2, never a
refusal only after the simulation started.

* the base-rate profile CSV (``disturbance.base_rate.profile_csv``,
  :func:`check_profile_csv`): read by :func:`models.disturbance_profile.check_profile`
  (the run's own reader: columns, every cell, time strictly increasing, the length the run
  needs), and its largest rate within ``metrics.divergence_rate_dps``;
* a gimbal ``model_file`` (MJCF, :func:`read_model_file` and :func:`compile_model`): at
  most :data:`MAX_MODEL_BYTES`, UTF-8 text (:func:`models.base.textfile.read_text`), at
  most :data:`MAX_MODEL_BODIES` bodies and :data:`MAX_MODEL_ELEMENTS` elements,
  self-contained (no ``file=`` attribute: an ``<include>`` or an asset would be read by
  MuJoCo from a path relative to the working folder, unchecked), compiled by MuJoCo with
  its error as the message, an arena of at most :data:`MAX_MODEL_ARENA_BYTES` per run, and
  holding the joints, actuators and sensors of the generated model by name (the runner
  looks them up), the sensors at their places.

:func:`check_loaded_file` is the part of those checks a sweep runs on every loaded file
before hashing it for a point's identity (:mod:`sim.studies.sweep_identity`): a regular
file within its cap (:data:`FILE_CAPS`), found from ``stat`` alone (a pipe would block
the read, a device could answer forever).
"""

from __future__ import annotations

import os
import re
from pathlib import Path
from typing import TYPE_CHECKING

from models.base.errors import ScenarioError
from models.base.textfile import check_regular, not_regular, read_text, size_text
from models.disturbance_profile import MAX_PROFILE_BYTES
from models.gimbal import BASE_JOINTS, SENSOR_LAYOUT

if TYPE_CHECKING:
    import mujoco

    from sim.core.scenario import Scenario

# Importing this module is light: MuJoCo is imported by :func:`compile_model`, so the reads
# and checks before it (the profile CSV, the model file's text) cost no second of imports.

__all__ = [
    "MAX_MODEL_BYTES",
    "MAX_MODEL_BODIES",
    "MAX_MODEL_ELEMENTS",
    "MAX_MODEL_ARENA_BYTES",
    "FILE_CAPS",
    "check_loaded_file",
    "check_profile_csv",
    "read_model_file",
    "compile_model",
]

#: The largest ``gimbal.model_file`` read, bytes (the generated gimbal is some 6 KB).
MAX_MODEL_BYTES = 1 * 2**20
#: The most bodies and elements a ``gimbal.model_file`` may have (the generated gimbal has
#: 6 bodies and some 60 elements): MuJoCo's compile time grows faster than the square of the
#: bodies (2000 took 0.7 s, 4000 3.3 s, 8000 45 s on this machine), so a 380 KB file of
#: bodies took 45 s before any check; 100 bodies and 5000 elements compile in well under 1 s.
MAX_MODEL_BODIES = 100
MAX_MODEL_ELEMENTS = 5000
#: The largest arena (``<size memory=...>``) a model may ask for, bytes: MuJoCo allocates it
#: for every run of a batch (the generated gimbal's default is some 13 MiB).
MAX_MODEL_ARENA_BYTES = 256 * 2**20
_KEY = "gimbal.model_file"
_MODEL_WHY = "the generated gimbal is some 6 KB; MuJoCo's compile time grows with the model"
#: Each loaded file's key (:data:`sim.core.inputs.FILE_KEYS`): its cap in bytes, what it
#: is, and why the cap is what it is (for the message).
FILE_CAPS = {
    _KEY: (MAX_MODEL_BYTES, "MJCF model", _MODEL_WHY),
    "disturbance.base_rate.profile_csv.file": (MAX_PROFILE_BYTES, "profile CSV", ""),
}
_TORQUES = [("torque_azimuth", 1), ("torque_elevation", 1)]
_COMMENT = re.compile(r"<!--.*?-->", re.DOTALL)
_ELEMENT = re.compile(r"<\s*([A-Za-z_][\w.-]*)")
_FILE_ATTR = re.compile(r"<\s*([A-Za-z_][\w.-]*)[^<>]*?\b(file|meshdir|texturedir|assetdir)\s*=", re.DOTALL)


def check_loaded_file(key: str, path: Path) -> None:
    """Refuse the file ``path`` named by the scenario key ``key`` (:data:`FILE_CAPS`) unless
    it is a regular file within its cap, from ``stat`` alone, with the messages of the read.

    Raises
    ------
    ScenarioError
        Against ``path`` and ``key``: missing, a folder, a device, pipe or socket,
        unreadable, or larger than its cap.
    """
    cap, what, why = FILE_CAPS[key]
    check_regular(path, key, cap, what, why)


def _scenario_dir(file: Path | None) -> Path:
    return file.parent if file is not None else Path.cwd()


def check_profile_csv(scn: Scenario, file: Path | None) -> None:
    """Read and check the profile CSV of ``scn`` (module docstring), if it has one."""
    from models.disturbance_profile import check_profile

    prof = scn.disturbance.base_rate.profile_csv
    if prof is None:
        return
    key = "disturbance.base_rate.profile_csv"
    peaks = check_profile(prof, _scenario_dir(file), file, key, scn.n_ticks, scn.control_hz)
    lim = scn.metrics.divergence_rate_dps
    for axis, peak in peaks.items():
        if not peak <= lim:
            path = Path(prof.file) if Path(prof.file).is_absolute() else _scenario_dir(file) / prof.file
            raise ScenarioError(
                path,
                f"{key}.columns.{axis}",
                f"the profile's rate about {axis} reaches {peak:.6g} deg/s, beyond metrics.divergence_rate_dps "
                f"({lim:g} deg/s), the largest rate this scenario treats as physical",
            )


def read_model_file(scn: Scenario, file: Path | None) -> str:
    """The MJCF text of ``gimbal.model_file`` (relative to the scenario's folder), read and
    checked (module docstring; the compile is :func:`compile_model`)."""
    mpath = Path(os.path.realpath(_scenario_dir(file) / str(scn.gimbal.model_file)))
    if (why := not_regular(mpath, "MJCF model")) is not None and why.startswith("no such"):  # (else the read names it)
        raise ScenarioError(file, _KEY, f"no such MJCF file: {mpath}")
    xml = read_text(mpath, _KEY, MAX_MODEL_BYTES, "MJCF model", _MODEL_WHY)
    text = _COMMENT.sub("", xml)
    tags = _ELEMENT.findall(text)
    n_body = sum(t == "body" for t in tags)
    if n_body > MAX_MODEL_BODIES or len(tags) > MAX_MODEL_ELEMENTS:
        raise ScenarioError(
            mpath,
            _KEY,
            f"{n_body} bodies and {len(tags)} elements; a gimbal model may have at most {MAX_MODEL_BODIES} bodies "
            f"and {MAX_MODEL_ELEMENTS} elements (MuJoCo's compile time grows faster than the square of the "
            "bodies; the generated gimbal has 6)",
        )
    hit = _FILE_ATTR.search(text)
    if hit is not None:
        raise ScenarioError(
            mpath,
            _KEY,
            f"<{hit.group(1)} {hit.group(2)}=...>: the model must be self-contained (no <include>, mesh, "
            "texture, height field or directory files): it is compiled from its text, where a file would be "
            "looked for relative to the working folder",
        )
    return xml


def compile_model(xml: str, scn: Scenario, file: Path | None) -> mujoco.MjModel:
    """MuJoCo's model of ``xml``; a model that does not compile, or lacks the generated
    model's sensors, is refused against ``gimbal.model_file`` (and its file)."""
    import mujoco

    where = file
    if scn.gimbal.model_file:
        where = Path(os.path.realpath(_scenario_dir(file) / str(scn.gimbal.model_file)))
    try:
        model = mujoco.MjModel.from_xml_string(xml)
    except (ValueError, RuntimeError, MemoryError) as exc:
        why = " ".join(str(exc).split())
        raise ScenarioError(where, _KEY, f"MJCF does not compile ({size_text(len(xml))}): {why}") from None
    if model.narena > MAX_MODEL_ARENA_BYTES:
        raise ScenarioError(
            where,
            _KEY,
            f"<size memory=...> asks for {size_text(int(model.narena))} per run; at most "
            f"{size_text(MAX_MODEL_ARENA_BYTES)} (MuJoCo allocates it for every run of a batch)",
        )
    n_sensor = sum(size for _name, size in SENSOR_LAYOUT)
    if model.nsensordata != n_sensor:
        raise ScenarioError(where, _KEY, f"the model must have the sensors {SENSOR_LAYOUT}")
    dt = float(model.opt.timestep)
    if abs(dt * float(scn.physics_hz) - 1.0) > 1e-9:
        raise ScenarioError(
            where,
            _KEY,
            f"<option timestep={dt:g}> is not 1/physics_hz ({1.0 / float(scn.physics_hz):g} s): every tick count of "
            "the run is in physics steps of 1/physics_hz; set the timestep or physics_hz to agree",
        )
    missing = _missing_names(model)
    if missing:
        raise ScenarioError(
            where,
            _KEY,
            f"the model lacks {', '.join(missing[:6])}{' ...' if len(missing) > 6 else ''}: it must define the joints, "
            "actuators and sensors of the generated model, with the same names (sensors in the generated order)",
        )
    return model


def _missing_names(model: mujoco.MjModel) -> list[str]:
    """What the runner looks up by name that ``model`` lacks: the base and gimbal joints (one
    dof each), the motors, the base servos, and each sensor of
    :data:`models.gimbal.SENSOR_LAYOUT` at its place and size."""
    out = []

    def lookup(kind: str, name: str):
        try:
            return getattr(model, kind)(name)
        except KeyError:
            out.append(f"{kind} '{name}'")
            return None

    for jn in (*BASE_JOINTS, "azimuth", "elevation"):
        lookup("joint", jn)
    for an in ("motor_azimuth", "motor_elevation", *(f"servo_{jn}" for jn in BASE_JOINTS)):
        lookup("actuator", an)
    adr = 0
    # the layout's "motor_torque" is the two actuatorfrc sensors of models.gimbal.build_mjcf
    layout = [s for name, size in SENSOR_LAYOUT for s in (_TORQUES if name == "motor_torque" else [(name, size)])]
    for name, size in layout:
        sen = lookup("sensor", name)
        if sen is not None and (int(sen.adr[0]) != adr or int(sen.dim[0]) != size):
            out.append(f"sensor '{name}' of {size} values at {adr} (it has {int(sen.dim[0])} at {int(sen.adr[0])})")
        adr += size
    return out
