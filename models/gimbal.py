"""The two-axis gimbal plant: its scenario section and the MJCF built from it.

Bodies, from the world down (a standard azimuth-over-elevation EO gimbal)::

    world ── vehicle (3 slide + 3 hinge joints, stiff velocity servos follow the base motion)
               └─ [az_rotor ─ az_mode hinge] ─ yoke   (joint "azimuth", vehicle z axis)
                      └─ [el_rotor ─ el_mode hinge] ─ payload (joint "elevation", yoke y axis)
                             site "imu": MuJoCo <gyro>; the LOS is the payload's +x axis

The optional structural mode inserts a motor-side body and a compliant hinge between the
motor and the load (a two-mass system), on one axis.  The payload is mounted at the
scenario's elevation pointing angle: joint angles are deviations from that pointing.

The payload feels the vehicle only through what MuJoCo computes: bearing viscous damping
(joint ``damping``) and Coulomb friction (``frictionloss``), the mass imbalance (payload
centre of mass offset from the elevation axis, under gravity and base acceleration), the
cable (joint ``stiffness``), the motors' back-EMF, and the cross-coupling of the rigid
bodies.

Sign conventions: positive elevation rotation is about +y, which turns +x toward -z; the
pointing angle ``elevation_deg`` is positive above the horizon, so the payload body is
rotated by ``-elevation_deg`` about y.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from pydantic import Field

from models.base.schema import NonNeg, Pos, StrictModel

__all__ = [
    "AxisFriction",
    "StructuralMode",
    "GimbalConfig",
    "MotorParams",
    "AxisPlant",
    "build_mjcf",
    "axis_plants",
    "BASE_JOINTS",
    "SENSOR_LAYOUT",
]

GimbalAxis = Literal["azimuth", "elevation"]

#: Base joints in ctrl order: linear x, y, z then roll (x), pitch (y), yaw (z).
BASE_JOINTS = ("base_x", "base_y", "base_z", "base_roll", "base_pitch", "base_yaw")

#: Coulomb friction's soft constraint (MuJoCo ``solreffriction`` / ``solimpfriction``): a
#: sticking joint's rate decays with this time constant, s (MuJoCo raises it to two physics
#: steps below 2 kHz), and the constraint passes ``1 - FRICTION_IMPEDANCE`` of the applied
#: torque while stuck.  MuJoCo's defaults (20 ms, 0.9: a 95/s damper leaking 10 %) made the
#: metrics move with the physics rate by 5 % from 4 to 16 kHz (docs/integration.md).
FRICTION_STICK_S = 0.001
FRICTION_IMPEDANCE = 0.99

#: Sensor data layout (name, size) in ``d.sensordata`` order.
SENSOR_LAYOUT = (
    ("gyro", 3),  # the gyro's sensing element: payload rate (x, y, z), rad/s, latency applied
    ("rate_true", 3),  # the same rate without latency: the truth the metrics use
    ("base_gyro", 3),  # vehicle inertial rate, vehicle frame
    ("payload_quat", 4),  # payload orientation in the world (w, x, y, z)
    ("payload_pos", 3),
    ("base_quat", 4),
    ("base_pos", 3),
    ("yoke_quat", 4),
    ("motor_torque", 2),  # dcmotor output torque (azimuth, elevation), acc stage: one substep old
)


class AxisFriction(StrictModel):
    """Bearing friction of one gimbal axis."""

    viscous_nms_per_rad: NonNeg = Field(
        0.002, description="Viscous bearing friction b, N·m·s/rad (MuJoCo joint damping)."
    )
    coulomb_nm: NonNeg = Field(
        0.0,
        description="Coulomb bearing friction, N·m (MuJoCo joint frictionloss, near-ideal stiction: the "
        "joint sticks within FRICTION_STICK_S = 1 ms and passes 1 % of the applied torque while stuck).",
    )


class StructuralMode(StrictModel):
    """A compliant coupling between a motor and its load (two-mass resonance)."""

    axis: GimbalAxis = Field(description="Gimbal axis whose drive is compliant.")
    frequency_hz: Pos = Field(
        description="Resonance frequency of the two-mass system, Hz: k = (2 pi f)^2 J_m J_l / (J_m + J_l); "
        "below physics_hz / pi (its stiffness is integrated explicitly)."
    )
    damping: float = Field(0.02, gt=0.0, lt=1.0, description="Damping ratio of the mode.")
    motor_side_inertia_kgm2: Pos = Field(
        0.002,
        description="Inertia on the motor side of the compliance (rotor hub, shaft), kg·m², "
        "in addition to the motor rotor inertia.",
    )


class GimbalConfig(StrictModel):
    """Mechanical parameters of the two-axis gimbal (a 2-5 kg EO payload by default)."""

    model_file: str | None = Field(
        None,
        description="Optional MJCF file used instead of the generated model (path relative "
        "to the scenario file). It must define the joints, actuators and sensors of the "
        "generated model, with the same names.",
    )
    payload_mass_kg: Pos = Field(3.0, description="Payload (inner gimbal) mass, kg.")
    payload_inertia_kgm2: tuple[Pos, Pos, Pos] = Field(
        (0.012, 0.016, 0.016),
        description="Payload principal inertia about its x (LOS), y (elevation) and z axes "
        "through its centre of mass, kg·m².",
    )
    yoke_mass_kg: Pos = Field(2.0, description="Azimuth yoke (outer gimbal) mass, kg.")
    yoke_inertia_kgm2: tuple[Pos, Pos, Pos] = Field(
        (0.02, 0.02, 0.025), description="Yoke principal inertia (x, y, z), kg·m²."
    )
    elevation_deg: float = Field(0.0, ge=-85.0, le=85.0, description="Elevation pointing angle of the LOS, deg.")
    imbalance_m: tuple[float, float, float] = Field(
        (0.0, 0.0, 0.0),
        description="Payload centre of mass offset from the elevation axis, payload frame (x, y, z), m.",
    )
    friction: dict[GimbalAxis, AxisFriction] = Field(
        default_factory=lambda: {"azimuth": AxisFriction(), "elevation": AxisFriction()},
        description="Bearing friction per axis.",
    )
    cable_stiffness_nm_per_rad: dict[GimbalAxis, NonNeg] = Field(
        default_factory=lambda: {"azimuth": 0.0, "elevation": 0.0},
        description="Cable-wrap torsional stiffness per axis, N·m/rad.",
    )
    structural_mode: StructuralMode | None = Field(
        None, description="Optional structural mode (compliant motor-payload coupling)."
    )
    gravity: bool = Field(True, description="Apply gravity (9.81 m/s² along world -z).")


@dataclass(frozen=True)
class MotorParams:
    """Electrical parameters of one DC torque motor in SI (see models.motor)."""

    resistance_ohm: float
    inductance_h: float
    torque_constant_nm_per_a: float
    back_emf_v_s_per_rad: float
    rotor_inertia_kgm2: float

    @property
    def k(self) -> float:
        """The effective motor constant MuJoCo's dcmotor uses: sqrt(Kt Ke)."""
        return math.sqrt(self.torque_constant_nm_per_a * self.back_emf_v_s_per_rad)


@dataclass(frozen=True)
class AxisPlant:
    """Linear plant data of one axis, derived from the config (not from MuJoCo).

    ``inertia_kgm2`` is the whole inertia the motor accelerates when rigid (load plus
    rotor); with a structural mode it is split into ``motor_side_kgm2`` and
    ``load_kgm2`` joined by ``mode_stiffness`` / ``mode_damping``.
    ``sensor_gain`` is the factor from the joint rate to the payload-frame gyro axis
    (cos(elevation) for azimuth, 1 for elevation).
    """

    inertia_kgm2: float
    viscous_nms_per_rad: float
    coulomb_nm: float
    stiffness_nm_per_rad: float
    sensor_gain: float
    motor_side_kgm2: float = 0.0
    load_kgm2: float = 0.0
    mode_stiffness: float = 0.0
    mode_damping: float = 0.0

    @property
    def has_mode(self) -> bool:
        """True when the axis has a compliant structural mode."""
        return self.mode_stiffness > 0.0


def _payload_inertia_about_axes(g: GimbalConfig) -> tuple[float, float]:
    """Payload inertia about the elevation axis and about the azimuth (vertical) axis.

    Parallel-axis theorem with the imbalance offset ``r`` (payload frame), the payload
    tilted by the elevation angle ``e``: about y, ``Iyy + m (rx² + rz²)``; about the
    vertical, ``Ixx sin²e + Izz cos²e`` plus ``m`` times the squared horizontal distance.
    """
    m = g.payload_mass_kg
    ixx, iyy, izz = g.payload_inertia_kgm2
    rx, ry, rz = g.imbalance_m
    e = math.radians(g.elevation_deg)
    j_el = iyy + m * (rx**2 + rz**2)
    # COM in the yoke frame: rotate r about y by -e.
    c, s = math.cos(-e), math.sin(-e)
    px, py = c * rx + s * rz, ry
    j_vert = ixx * math.sin(e) ** 2 + izz * math.cos(e) ** 2 + m * (px**2 + py**2)
    return j_el, j_vert


def axis_plants(g: GimbalConfig, motors: dict[str, MotorParams]) -> dict[str, AxisPlant]:
    """Linear plant parameters of both axes, computed from the scenario (the oracle side).

    Returns ``{"azimuth": AxisPlant, "elevation": AxisPlant}``.
    """
    j_el_load, j_vert = _payload_inertia_about_axes(g)
    j_az_load = g.yoke_inertia_kgm2[2] + j_vert
    if g.structural_mode is not None and g.structural_mode.axis == "elevation":
        # the elevation motor-side body turns with the yoke (its z inertia, see build_mjcf)
        j_az_load += g.structural_mode.motor_side_inertia_kgm2
    out: dict[str, AxisPlant] = {}
    for axis, j_load, gain in (
        ("azimuth", j_az_load, math.cos(math.radians(g.elevation_deg))),
        ("elevation", j_el_load, 1.0),
    ):
        mot = motors[axis]
        fr = g.friction.get(axis, AxisFriction())
        mode = g.structural_mode if (g.structural_mode and g.structural_mode.axis == axis) else None
        kw: dict[str, float] = {}
        if mode is not None:
            jm = mot.rotor_inertia_kgm2 + mode.motor_side_inertia_kgm2
            jr = jm * j_load / (jm + j_load)
            w = 2 * math.pi * mode.frequency_hz
            kw = dict(
                motor_side_kgm2=jm,
                load_kgm2=j_load,
                mode_stiffness=w**2 * jr,
                mode_damping=2 * mode.damping * w * jr,
            )
            total = jm + j_load
        else:
            total = j_load + mot.rotor_inertia_kgm2
        out[axis] = AxisPlant(
            inertia_kgm2=total,
            viscous_nms_per_rad=fr.viscous_nms_per_rad,
            coulomb_nm=fr.coulomb_nm,
            stiffness_nm_per_rad=g.cable_stiffness_nm_per_rad.get(axis, 0.0),
            sensor_gain=gain,
            **kw,
        )
    return out


def _vec(v) -> str:
    return " ".join(f"{float(x):.12g}" for x in v)


def build_mjcf(
    g: GimbalConfig,
    motors: dict[str, MotorParams],
    *,
    physics_hz: float,
    amplifier_mode: str,
    supply_v: float,
    current_limit_a: float | None,
    gyro_latency_s: float = 0.0,
    base_servo_kv: tuple[float, float] = (2.0e6, 2.0e5),
) -> str:
    """Return the MJCF text of the gimbal for this scenario.

    Parameters
    ----------
    g, motors
        Mechanical section and the resolved motor of each axis.
    physics_hz
        Physics rate; the timestep is ``1/physics_hz``.
    amplifier_mode
        ``"voltage"``: the motor's control is its terminal voltage (a PWM amplifier),
        limited to ``±supply_v``; the winding current is integrated exactly per physics
        step (:mod:`models.winding`: a user actuator whose dynamics are a C callback,
        the same ``K = sqrt(Kt Ke)``, back-EMF and supply clamp as MuJoCo's dcmotor).
        ``"current"``: a current-mode amplifier, modelled as
        the dcmotor's torque feed-forward input (``input="ff"``), whose on-board driver
        applies ``v = (R/K) tau + K omega``, clamped to ``supply_v``; the current loop is
        taken as ideal (no inductance), its command limited to ``current_limit_a``.
    gyro_latency_s
        Latency of the gyro's signal path, applied by MuJoCo's sensor ``delay``.
    base_servo_kv
        Velocity-servo gains of the vehicle's linear and angular joints; with the vehicle
        mass 1000 kg and inertia 10 kg·m² they give servo bandwidths of 2000 and 20000
        rad/s.  implicitfast treats them implicitly, so they are stable at any timestep.
    """
    dt = 1.0 / physics_hz
    m = g.payload_mass_kg
    ixx, iyy, izz = g.payload_inertia_kgm2
    yx, yy, yz = g.yoke_inertia_kgm2
    fr = {a: g.friction.get(a, AxisFriction()) for a in ("azimuth", "elevation")}
    cable = g.cable_stiffness_nm_per_rad
    mode = g.structural_mode
    el = g.elevation_deg

    imp = f"{FRICTION_IMPEDANCE:g} {FRICTION_IMPEDANCE:g} 0.001 0.5 2"
    stick = f' solreffriction="{FRICTION_STICK_S:.12g} 1" solimpfriction="{imp}"'

    def joint(name: str, axis: str, ax: str, mot: MotorParams | None) -> str:
        arm = mot.rotor_inertia_kgm2 if mot is not None else 0.0
        return (
            f'<joint name="{name}" type="hinge" axis="{ax}" damping="{fr[axis].viscous_nms_per_rad:.12g}" '
            f'frictionloss="{fr[axis].coulomb_nm:.12g}"{stick if fr[axis].coulomb_nm > 0 else ""} '
            f'stiffness="{cable.get(axis, 0.0):.12g}" armature="{arm:.12g}"/>'
        )

    def drive(axis: str, ax: str, load_body: str, load_inertial: str, inner: str) -> str:
        """Joint + body of one axis, rigid or through a structural mode."""
        mot = motors[axis]
        euler = f' euler="{_vec([0, -el, 0])}"' if axis == "elevation" else ""
        if mode is not None and mode.axis == axis:
            plants = axis_plants(g, motors)
            p = plants[axis]
            return (
                f'<body name="{axis[:2]}_rotor">{joint(axis, axis, ax, mot)}'
                f'<inertial pos="0 0 0" mass="0.1" diaginertia="{_vec([mode.motor_side_inertia_kgm2] * 3)}"/>'
                f'<body name="{load_body}"{euler}>'
                f'<joint name="{axis[:2]}_mode" type="hinge" axis="{ax}" stiffness="{p.mode_stiffness:.12g}" '
                f'damping="{p.mode_damping:.12g}"/>{load_inertial}{inner}</body></body>'
            )
        return f'<body name="{load_body}"{euler}>{joint(axis, axis, ax, mot)}{load_inertial}{inner}</body>'

    payload_inertial = (
        f'<inertial pos="{_vec(g.imbalance_m)}" mass="{m:.12g}" diaginertia="{_vec([ixx, iyy, izz])}"/>'
        '<geom type="box" size="0.1 0.06 0.06" contype="0" conaffinity="0" rgba="0.2 0.4 0.8 1"/>'
    )
    delay = ""
    if gyro_latency_s > 0:
        nsample = int(math.ceil(gyro_latency_s / dt)) + 2
        delay = f' delay="{gyro_latency_s:.12g}" nsample="{nsample}" interp="linear"'
    payload_inner = '<site name="imu" pos="0 0 0"/>'
    payload = drive("elevation", "0 1 0", "payload", payload_inertial, payload_inner)
    yoke_inertial = (
        f'<inertial pos="0 0 0" mass="{g.yoke_mass_kg:.12g}" diaginertia="{_vec([yx, yy, yz])}"/>'
        '<geom type="cylinder" size="0.02 0.12" euler="90 0 0" contype="0" conaffinity="0"/>'
    )
    yoke = drive("azimuth", "0 0 1", "yoke", yoke_inertial, payload)

    if amplifier_mode == "voltage":  # the winding integrated exactly per step (models.winding)
        from models.winding import actuator_xml

        act = [
            actuator_xml(
                f"motor_{a}",
                a,
                k=motors[a].k,
                resistance_ohm=motors[a].resistance_ohm,
                inductance_h=motors[a].inductance_h,
                physics_hz=physics_hz,
                supply_v=supply_v,
            )
            for a in ("azimuth", "elevation")
        ]
    else:
        act = []
        for a in ("azimuth", "elevation"):
            mp = motors[a]
            tmax = mp.k * (current_limit_a or 1e9)
            act.append(
                f'<dcmotor name="motor_{a}" joint="{a}" input="ff" resistance="{mp.resistance_ohm:.12g}" '
                f'motorconst="{mp.torque_constant_nm_per_a:.12g} {mp.back_emf_v_s_per_rad:.12g}" '
                f'controller="0 0 0 0 0 {supply_v:.12g}" ctrllimited="true" ctrlrange="{-tmax:.12g} {tmax:.12g}"/>'
            )
    kv_lin, kv_ang = base_servo_kv
    servos = "".join(
        f'<velocity name="servo_{j}" joint="{j}" kv="{kv_lin if j in BASE_JOINTS[:3] else kv_ang:.12g}"/>'
        for j in BASE_JOINTS
    )
    grav = "0 0 -9.81" if g.gravity else "0 0 0"
    return f"""<mujoco model="losim_gimbal">
  <option timestep="{dt:.12g}" integrator="implicitfast" gravity="{grav}"/>
  <worldbody>
    <body name="vehicle" pos="0 0 1" gravcomp="1">
      <joint name="base_x" type="slide" axis="1 0 0"/>
      <joint name="base_y" type="slide" axis="0 1 0"/>
      <joint name="base_z" type="slide" axis="0 0 1"/>
      <joint name="base_yaw" type="hinge" axis="0 0 1"/>
      <joint name="base_pitch" type="hinge" axis="0 1 0"/>
      <joint name="base_roll" type="hinge" axis="1 0 0"/>
      <inertial pos="0 0 0" mass="1000" diaginertia="10 10 10"/>
      <geom type="box" size="0.3 0.3 0.02" pos="0 0 -0.05" contype="0" conaffinity="0" rgba="0.5 0.5 0.5 1"/>
      <site name="base_imu"/>
      {yoke}
    </body>
  </worldbody>
  <actuator>
    {servos}
    {"".join(act)}
  </actuator>
  <sensor>
    <gyro name="gyro" site="imu"{delay}/>
    <gyro name="rate_true" site="imu"/>
    <gyro name="base_gyro" site="base_imu"/>
    <framequat name="payload_quat" objtype="body" objname="payload"/>
    <framepos name="payload_pos" objtype="body" objname="payload"/>
    <framequat name="base_quat" objtype="body" objname="vehicle"/>
    <framepos name="base_pos" objtype="body" objname="vehicle"/>
    <framequat name="yoke_quat" objtype="body" objname="yoke"/>
    <actuatorfrc name="torque_azimuth" actuator="motor_azimuth"/>
    <actuatorfrc name="torque_elevation" actuator="motor_elevation"/>
  </sensor>
</mujoco>
"""


def mass_matrix_diag(model_xml: str) -> np.ndarray:
    """Joint-space inertia diagonal of the gimbal joints at the initial pose (for tests)."""
    import mujoco

    mdl = mujoco.MjModel.from_xml_string(model_xml)
    d = mujoco.MjData(mdl)
    mujoco.mj_forward(mdl, d)
    full = np.zeros((mdl.nv, mdl.nv))
    mujoco.mj_fullM(mdl, d, full)
    return np.diag(full)
