#!/usr/bin/env python3
"""The paper's five-bar, or a URDF arm, simulated by MuJoCo, as a
plant-side bridge.

It serves `nncomp/<instance>/...` in `nncomp-plant`'s place, with a physics
engine nobody in this project wrote: the real `nncomp-controller` (lockstep
or real time) and `nncomp conform` run against it unchanged. Everything the
contract asks of a plant (pairing, validation, the sequence bound, the
watchdog and its hold stage, follow and free-run clocking, the counters)
comes from the project's Python wire module, examples/python_bridge.py,
whose `Bridge` class this script subclasses; this file only adds the robot:
`advance` (one sample period of MuJoCo under a torque) and `reading` (the
sensors). Needs `pip install iceoryx2==0.10.0 mujoco==4.1.0`.

    python3 examples/mujoco_bridge.py --instance lab1 --preset tuned-case1 &
    # after its "mujoco_bridge: ready" line:
    ./target/release/nncomp-controller --instance lab1 --preset tuned-case1 --lockstep

The experiment file
-------------------
Read as nncomp-plant reads it: `--preset NAME` (default tuned-case1, a file
of presets/) with `--config FILE` layered over it, table by table. The
bridge takes these keys (missing keys take the documented defaults; the
others are the controller's, or the project's own simulator's, and are not
read here):

- `[run] sample_period_s`: T;
- `[robot] link1_m, link2_m, elbow` for the five-bar; for `model =
  "urdf"`, `urdf, base_link, tool_link, tool_offset_m, gravity_m_s2,
  home_q_rad, tool_orientation` instead, the arm built by
  examples/mujoco_arm.py (its docstring: how the URDF is loaded and where
  the arm starts);
- `[surface] point_m, normal` (for the five-bar, a plane perpendicular to
  the x-y plane);
- `[plant] clock, torque_limit_nm, safe_torque, safe_damping_nm_s,
  watchdog_periods, hold_last_periods, initial_position_m, initial_gap_m`
  (`over_limit` must be "reject");
- `[plant.dynamics] m11, m22, m12, coriolis` (the five-bar's);
- `[plant.sensors]` (below).

`[plant.contact]` and `[plant] substeps` describe the project's own wall and
integrator; here MuJoCo's contact and step stand in for them (the options
below).

The five-bar as a serial arm
----------------------------
The reduced five-bar of eqs. (43)-(44), in the paper's absolute angles q1
(link 1) and q2 (link 2, which points along q2 + pi from the elbow: the
tool is at p = l1 (cos q1, sin q1) - l2 (cos q2, sin q2), eq. 46), has

    M(q) = [ m11                -m12 cos(q2 - q1) ]
           [ -m12 cos(q2 - q1)   m22              ]
    C(q, q') q' = ( c sin(q2 - q1) q2'^2,  -c sin(q2 - q1) q1'^2 ),  g = 0.

A serial two-link arm moving in the x-y plane (hinges along z, no gravity)
whose link 1 has length l1, mass m1, centre of mass lc1 from the shoulder
and inertia I1 about it, and whose link 2 has mass m2, centre of mass lc2
from the elbow along the link and inertia I2 about it, has, written in the
same absolute link angles (its centre of mass at l1 u(q1) - lc2 u(q2), with
u(a) = (cos a, sin a)),

    T = 1/2 (I1 + m1 lc1^2 + m2 l1^2) q1'^2 + 1/2 (I2 + m2 lc2^2) q2'^2
        - m2 l1 lc2 cos(q2 - q1) q1' q2',

so its M is the five-bar's exactly when

    m11 = I1 + m1 lc1^2 + m2 l1^2,   m22 = I2 + m2 lc2^2,   m12 = m2 l1 lc2,

and then the Christoffel symbols of that M give the bias above with
c = m12: MuJoCo's bias follows from its M, so the bridge refuses a
`coriolis` other than `m12` (0.476, the misprint of eq. 44, is no
mechanism). Three equations, six unknowns: the choice made here is

    lc2 = sign(m12) l1 sqrt(m22 / m11),  m2 = |m12| / (l1 |lc2|),
    I2 = m22 - m2 lc2^2 = m22 - |m12| sqrt(m22 / m11),
    lc1 = 0 (link 1 balanced on the shoulder),  m1 = 1 kg,
    I1 = m11 - m2 l1^2 = m11 - |m12| sqrt(m11 / m22),

both inertias positive whenever |m12| < sqrt(m11 m22), which
`[plant.dynamics]` requires (m12 = 0: lc2 = 0, m2 l1^2 = m11 / 2). Any
other split of the same three sums gives the same M; only they are
observable.

MuJoCo's hinges are relative: the shoulder angle is the angle of link 1,
the elbow angle that of link 2 relative to link 1, with link 2 built along
its body's -x axis (so that the elbow angle is 0 when link 2 points back
along link 1, where q2 = q1). Hence

    qpos = (q1, q2 - q1),   qvel = (q1', q2' - q1'),
    q = T_q qpos with T_q = [[1, 0], [1, 1]],

and, by virtual work (tau . dq = tau_mj . dqpos), the torques map by the
transpose: qfrc_applied = T_q^T tau = (tau1 + tau2, tau2). Back in nncomp's
coordinates M = T_q^-T M_mj T_q^-1 and C q' = T_q^-T qfrc_bias.
`--states FILE` prints both at given states; tests/mujoco_bridge.rs
compares them with the project's model (FiveBarDynamics): equal within
1e-9 relative.

The wall and its force
----------------------
The `[surface]` plane is a MuJoCo plane geom whose z axis is the surface
normal, a frictionless contact (condim 1) with a sphere of
`--tool-radius-m` centred on the tool point, in an explicit contact pair
with the options' solref and solimp (no other geom collides). The plane is
placed one radius into the wall, so that MuJoCo's contact distance is
exactly Phi(q) = n . (p - point), the constraint of eq. (47): negative is
penetration. The contact is unilateral and soft (MuJoCo has no rigid
contact), where the project's default wall is rigid and bilateral.

The measured force is the normal component of `mj_contactForce` of that
pair's contacts (the contact frame's first axis is the normal; MuJoCo's
normal force is positive when it pushes the bodies apart), i.e. the
contract's lambda: the surface's push on the tool along `[surface] normal`,
positive pressing. It is read as the project's simulator reads lambda: at
the end of each sample, evaluated (mj_forward) with the torque held during
it. The state carries the wrench too (force lambda n, no moment:
WRENCH_VALID), as nncomp-plant's five-bar does. IN_CONTACT is set while
MuJoCo has a contact in the pair.

Stepping
--------
One sample is `--substeps` mj_step calls of T / substeps each with the
held torque (MuJoCo's `--integrator`), then one mj_forward for the
reading. MuJoCo's automatic reset on a diverged state is off: a non-finite
state, or one MuJoCo warned about, is a fatal bridge fault (the last good
state is published with FAULT, and the bridge exits with status 1).

Sensors (`[plant.sensors]`)
---------------------------
Modelled as the project's simulator models them:
force = round_to(lambda + bias + sigma N(0, 1), force_resolution_n), with
the same SplitMix64 generator and Box-Muller draw from `seed` (one draw per
sample, also for the initial state); each angle rounded to
2 pi / encoder_counts_per_rev; velocity exact, or "differenced" (the
quantised angles differenced over one sample, 0 for the initial state).
A URDF arm publishes its N joints (joint_count N) and reads the force as
nncomp-plant's arm does: along the normal, without a wrench (WRENCH_VALID
clear), or with `force_sensor = "six-axis"` the wrench the frictionless
surface exerts on the tool, lambda R^T n in the tool frame and no moment,
each axis read with the noise, bias and resolution (six draws after the
normal force's), and `contact_force_n = n . R(q) f` at the measured
angles. The safe torque
("damping": -D q', or "zero") uses the measured velocity, as nncomp-plant's
runtime does, plus for a URDF arm the torque that holds it against gravity
where it is (MuJoCo's g(q), as nncomp-plant's arm adds its own).

Stops on SIGTERM or SIGINT, after --commands N commands, or after --timeout
seconds, then prints the wire module's JSON counters on stdout, with
`max_penetration_m` (the deepest MuJoCo contact distance seen, m, as a
positive depth) and `samples_out_of_contact`.
"""

import argparse
import json
import math
import os
import signal
import sys
import tomllib

import numpy as np

import python_bridge as wire

try:
    import mujoco
except ImportError as e:  # pragma: no cover - depends on the machine
    raise SystemExit(f"mujoco_bridge: cannot import mujoco ({e}): "
                     "python3 -m pip install mujoco==4.1.0")

import mujoco_arm

NAME = "mujoco_bridge"
HERE = os.path.dirname(os.path.abspath(__file__))
PRESET_DIR = os.path.join(HERE, os.pardir, "presets")
DEFAULT_PRESET = "tuned-case1"

# The keys this bridge reads, with the defaults of presets/tuned-case1.toml
# (the reference of the format).
DEFAULTS = {
    "run": {"sample_period_s": 0.001},
    "robot": {
        "model": "five-bar", "link1_m": 0.4, "link2_m": 0.61, "elbow": "up",
        # A URDF arm's (docs/ROBOTS.md); gravity None: (0, 0, -9.81).
        "urdf": "", "base_link": "", "tool_link": "", "tool_offset_m": [0.0, 0.0, 0.0],
        "gravity_m_s2": None, "home_q_rad": [], "tool_orientation": "normal",
    },
    "surface": {"kind": "plane", "point_m": [0.55, 0.0, 0.0], "normal": [1.0, 0.0, 0.0]},
    "plant": {
        "clock": "follow",
        "torque_limit_nm": 50.0,
        "over_limit": "reject",
        "safe_torque": "damping",
        "safe_damping_nm_s": 2.0,
        "watchdog_periods": 3,
        "hold_last_periods": 20,
        "initial_position_m": 0.35,
        "initial_gap_m": 0.0,
        "dynamics": {"m11": 1.747, "m22": 1.439, "m12": 0.467, "coriolis": 0.467},
        "sensors": {
            "seed": 1,
            "force_noise_sigma_n": 0.0,
            "force_bias_n": 0.0,
            "force_resolution_n": 0.0,
            "encoder_counts_per_rev": 0,
            "velocity": "exact",
            "force_sensor": "normal",
        },
    },
}

# The options' defaults: MuJoCo's own solref and solimp for the contact, two
# steps per sample (as the project's rigid wall takes two RK4 steps), and
# MuJoCo's RK4.
DEFAULT_SOLREF = (0.02, 1.0)
DEFAULT_SOLIMP = (0.9, 0.95, 0.001, 0.5, 2.0)
DEFAULT_SUBSTEPS = 2
DEFAULT_INTEGRATOR = "RK4"
INTEGRATORS = ("Euler", "RK4", "implicit", "implicitfast")
DEFAULT_TOOL_RADIUS_M = 0.01
# A start closer to the singularity sin(q1 - q2) = 0 is refused, as the
# project's simulator refuses it.
MIN_START_SINGULARITY = 1e-3
# |normal| may differ from 1 by this much before it is refused (then
# normalised), as `[surface]` is read.
UNIT_TOLERANCE = 1e-6
# The link-1 mass of the serial arm, kg: on the shoulder axis, it does not
# enter M.
LINK1_MASS_KG = 1.0


def fail(message):
    raise SystemExit(f"{NAME}: {message}")


# ---------------------------------------------------------------------------
# The experiment file
# ---------------------------------------------------------------------------


def merge(base, top):
    """Overwrites `base` with `top`, table by table (as the Rust loader)."""
    for key, value in top.items():
        if isinstance(value, dict) and isinstance(base.get(key), dict):
            merge(base[key], value)
        else:
            base[key] = value


def read_toml(path, what):
    try:
        with open(path, "rb") as f:
            return tomllib.load(f)
    except OSError as e:
        fail(f"cannot read {what} {path}: {e}")
    except tomllib.TOMLDecodeError as e:
        fail(f"{what} {path} is not valid TOML: {e}")


def load_experiment(preset, config_path):
    """The defaults, then preset `preset`, then the file `config_path`."""
    experiment = json.loads(json.dumps(DEFAULTS))
    path = os.path.join(PRESET_DIR, f"{preset}.toml")
    if not os.path.isfile(path):
        known = sorted(n[:-5] for n in os.listdir(PRESET_DIR) if n.endswith(".toml"))
        fail(f"unknown preset {preset!r}; known: {', '.join(known)}")
    merge(experiment, resolved(read_toml(path, "preset"), PRESET_DIR))
    if config_path:
        merge(experiment, resolved(read_toml(config_path, "--config"),
                                   os.path.dirname(os.path.abspath(config_path))))
    return experiment


def resolved(layer, directory):
    """`layer` with a relative `[robot] urdf` read from `directory`, the
    directory of the file that names it (as the Rust loader reads it);
    `builtin:NAME` stays."""
    robot = layer.get("robot", {})
    urdf = robot.get("urdf")
    if isinstance(urdf, str) and urdf and not urdf.startswith("builtin:") \
            and not os.path.isabs(urdf):
        robot["urdf"] = os.path.join(directory, urdf)
    return layer


def number(table, section, key, check=None, rule=""):
    value = table[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        fail(f"{section}.{key} = {value!r}: must be a finite number")
    if check is not None and not check(value):
        fail(f"{section}.{key} = {value!r}: {rule}")
    return float(value)


def choice(table, section, key, allowed):
    value = table[key]
    if value not in allowed:
        fail(f"{section}.{key} = {value!r}: this bridge takes "
             + " or ".join(repr(a) for a in allowed))
    return value


def unit_normal(surface):
    """`[surface] point_m` and the unit `normal`, checked, as 3-tuples."""
    choice(surface, "surface", "kind", ("plane",))
    point, normal = surface["point_m"], surface["normal"]
    if len(point) != 3 or len(normal) != 3:
        fail("surface.point_m and surface.normal take three numbers")
    length = math.sqrt(sum(v * v for v in normal))
    if not math.isfinite(length) or abs(length - 1.0) > UNIT_TOLERANCE:
        fail(f"surface.normal = {normal!r}: must be a unit vector")
    return tuple(float(v) for v in point), tuple(v / length for v in normal)


class Runtime:
    """What every robot of this bridge reads: `[run] sample_period_s`, the
    runtime keys of `[plant]` and `[plant.sensors]`, checked."""

    # The force sensors the robot can have.
    force_sensors = ("normal",)

    def __init__(self, experiment):
        run, plant, sensors = experiment["run"], experiment["plant"], experiment["plant"]["sensors"]
        positive = (lambda v: v > 0, "must be > 0")
        self.period_s = number(run, "run", "sample_period_s", lambda v: 1e-5 <= v <= 0.1,
                               "must be in [1e-5, 0.1]")
        self.period_ns = round(self.period_s * 1e9)
        self.clock = choice(plant, "plant", "clock", ("follow", "free-run"))
        self.torque_limit_nm = number(plant, "plant", "torque_limit_nm", *positive)
        choice(plant, "plant", "over_limit", ("reject",))
        self.safe_torque = choice(plant, "plant", "safe_torque", ("damping", "zero"))
        self.safe_damping = number(plant, "plant", "safe_damping_nm_s", lambda v: v >= 0,
                                   "must be >= 0")
        self.watchdog_periods = int(number(plant, "plant", "watchdog_periods",
                                           lambda v: v >= 0 and v == int(v),
                                           "must be a whole number >= 0"))
        self.hold_periods = int(number(plant, "plant", "hold_last_periods",
                                       lambda v: 0 <= v <= 1000 and v == int(v),
                                       "must be a whole number in [0, 1000]"))
        self.initial_gap_m = number(plant, "plant", "initial_gap_m", lambda v: 0 <= v <= 0.1,
                                    "must be in [0, 0.1]")
        s = "plant.sensors"
        self.seed = int(number(sensors, s, "seed", lambda v: v >= 0 and v == int(v),
                               "must be a whole number >= 0"))
        self.noise_sigma = number(sensors, s, "force_noise_sigma_n", lambda v: v >= 0,
                                  "must be >= 0")
        self.force_bias = number(sensors, s, "force_bias_n")
        self.force_resolution = number(sensors, s, "force_resolution_n", lambda v: v >= 0,
                                       "must be >= 0")
        self.counts_per_rev = int(number(sensors, s, "encoder_counts_per_rev",
                                         lambda v: v == 0 or 256 <= v <= 2**32,
                                         "must be 0 (exact) or in [256, 2^32]"))
        self.velocity = choice(sensors, s, "velocity", ("exact", "differenced"))
        self.force_sensor = choice(sensors, s, "force_sensor", self.force_sensors)


class Setup(Runtime):
    """The five-bar's experiment (`[robot] model = "five-bar"`), checked."""

    joint_count = 2

    def __init__(self, experiment):
        super().__init__(experiment)
        robot, plant = experiment["robot"], experiment["plant"]
        dynamics = plant["dynamics"]
        positive = (lambda v: v > 0, "must be > 0")
        choice(robot, "robot", "model", ("five-bar",))
        self.l1 = number(robot, "robot", "link1_m", *positive)
        self.l2 = number(robot, "robot", "link2_m", *positive)
        self.elbow = choice(robot, "robot", "elbow", ("up", "down"))
        point, normal = unit_normal(experiment["surface"])
        if normal[2] != 0.0:
            fail(f"surface.normal = {list(normal)!r}: the five-bar needs z = 0")
        self.point = point[:2]
        self.normal = normal[:2]
        self.initial_position_m = number(plant, "plant", "initial_position_m")
        d = "plant.dynamics"
        self.m11 = number(dynamics, d, "m11", *positive)
        self.m22 = number(dynamics, d, "m22", *positive)
        self.m12 = number(dynamics, d, "m12", lambda v: abs(v) < math.sqrt(self.m11 * self.m22),
                          "must satisfy |m12| < sqrt(m11 m22)")
        self.coriolis = number(dynamics, d, "coriolis")
        if abs(self.coriolis - self.m12) > 1e-12 * max(1.0, abs(self.m12)):
            fail(f"plant.dynamics.coriolis = {self.coriolis!r} differs from m12 = {self.m12!r}: "
                 "MuJoCo's Coriolis terms follow from its mass matrix, which gives "
                 "coriolis = m12 (the printed 0.476 of eq. 44 is no mechanism)")


class ArmSetup(Runtime):
    """A URDF arm's experiment (`[robot] model = "urdf"`), checked; the
    arm itself is built by examples/mujoco_arm.py."""

    force_sensors = ("normal", "six-axis")

    def __init__(self, experiment):
        super().__init__(experiment)
        robot = experiment["robot"]
        r = "robot"
        self.urdf = robot["urdf"]
        if not isinstance(self.urdf, str) or not self.urdf:
            fail("robot.urdf must name the URDF (a file, or builtin:NAME)")
        self.tool_link = robot["tool_link"]
        if not isinstance(self.tool_link, str) or not self.tool_link:
            fail("robot.tool_link must name the link that carries the tool")
        self.base_link = robot["base_link"]
        self.tool_offset_m = vector(robot, r, "tool_offset_m", 3)
        gravity = robot["gravity_m_s2"]
        self.gravity_m_s2 = ((0.0, 0.0, -9.81) if gravity is None
                             else vector(robot, r, "gravity_m_s2", 3))
        self.home_q_rad = vector(robot, r, "home_q_rad", None)
        self.tool_orientation = choice(robot, r, "tool_orientation", ("normal", "home"))
        self.point, self.normal = unit_normal(experiment["surface"])


def vector(table, section, key, length):
    value = table[key]
    if not isinstance(value, list) or (length is not None and len(value) != length) or \
            not all(isinstance(v, (int, float)) and not isinstance(v, bool)
                    and math.isfinite(v) for v in value):
        fail(f"{section}.{key} = {value!r}: must be "
             + (f"{length} " if length else "") + "finite numbers")
    return tuple(float(v) for v in value)


def setup_of(experiment):
    """The robot's setup: the five-bar's or a URDF arm's."""
    if experiment["robot"]["model"] == "urdf":
        return ArmSetup(experiment)
    return Setup(experiment)


# ---------------------------------------------------------------------------
# The five-bar as a serial arm (see the module docstring)
# ---------------------------------------------------------------------------


def serial_arm(setup):
    """Masses (kg), centres of mass (m, along each link) and inertias about
    the centres of mass (kg m^2) of a serial arm with the five-bar's M."""
    l1, m11, m22, m12 = setup.l1, setup.m11, setup.m22, setup.m12
    if m12 != 0.0:
        lc2 = math.copysign(l1 * math.sqrt(m22 / m11), m12)
        m2 = abs(m12) / (l1 * abs(lc2))
    else:
        lc2 = 0.0
        m2 = m11 / (2.0 * l1 * l1)
    return {
        "m1": LINK1_MASS_KG, "lc1": 0.0, "i1": m11 - m2 * l1 * l1,
        "m2": m2, "lc2": lc2, "i2": m22 - m2 * lc2 * lc2,
    }


# q = T_Q qpos; qfrc_applied = T_Q^T tau; M = T_Q^-T M_mj T_Q^-1.
T_Q = np.array([[1.0, 0.0], [1.0, 1.0]])
T_Q_INV = np.linalg.inv(T_Q)


def to_mujoco(q, dq):
    return (q[0], q[1] - q[0]), (dq[0], dq[1] - dq[0])


def from_mujoco(qpos, qvel):
    return (qpos[0], qpos[0] + qpos[1]), (qvel[0], qvel[0] + qvel[1])


def mjcf(setup, options):
    """The model as MJCF text."""
    arm = serial_arm(setup)
    h = setup.period_s / options.substeps
    r = options.tool_radius_m
    n = setup.normal
    wall = (setup.point[0] - r * n[0], setup.point[1] - r * n[1])
    f = repr

    def inertia(i):
        # The hinges turn about z; the other two axes never move.
        return f"{f(i)} {f(i)} {f(i)}"

    solref = " ".join(f(v) for v in options.solref)
    solimp = " ".join(f(v) for v in options.solimp)
    return f"""<mujoco model="nncomp-five-bar">
  <compiler angle="radian" inertiafromgeom="false"/>
  <option timestep="{f(h)}" gravity="0 0 0" integrator="{options.integrator}">
    <flag autoreset="disable"/>
  </option>
  <worldbody>
    <geom name="wall" type="plane" pos="{f(wall[0])} {f(wall[1])} 0"
          zaxis="{f(n[0])} {f(n[1])} 0" size="1 1 0.05" contype="0" conaffinity="0"/>
    <body name="link1">
      <joint name="shoulder" type="hinge" axis="0 0 1"/>
      <inertial pos="{f(arm['lc1'])} 0 0" mass="{f(arm['m1'])}"
                diaginertia="{inertia(arm['i1'])}"/>
      <body name="link2" pos="{f(setup.l1)} 0 0">
        <joint name="elbow" type="hinge" axis="0 0 1"/>
        <inertial pos="{f(-arm['lc2'])} 0 0" mass="{f(arm['m2'])}"
                  diaginertia="{inertia(arm['i2'])}"/>
        <site name="tool" pos="{f(-setup.l2)} 0 0"/>
        <geom name="tool" type="sphere" pos="{f(-setup.l2)} 0 0" size="{f(r)}"
              contype="0" conaffinity="0"/>
      </body>
    </body>
  </worldbody>
  <contact>
    <pair geom1="wall" geom2="tool" condim="1" solref="{solref}" solimp="{solimp}"/>
  </contact>
</mujoco>
"""


def start_configuration(setup):
    """The joint angles at rest at initial_position_m along the wall and
    initial_gap_m off it, on the elbow branch (the project's closed form)."""
    l1, l2 = setup.l1, setup.l2
    nx, ny = setup.normal
    tx, ty = -ny, nx
    s, gap = setup.initial_position_m, setup.initial_gap_m
    px = setup.point[0] + gap * nx + s * tx
    py = setup.point[1] + gap * ny + s * ty
    cos_delta = (l1 * l1 + l2 * l2 - px * px - py * py) / (2.0 * l1 * l2)
    if not abs(cos_delta) <= 1.0 - 1e-9:
        fail(f"plant.initial_position_m = {s!r} is out of the five-bar's reach")
    delta = math.acos(cos_delta) * (-1.0 if setup.elbow == "up" else 1.0)
    q1 = math.atan2(py, px) - math.atan2(l2 * math.sin(delta), l1 - l2 * cos_delta)
    q = (q1, q1 - delta)
    if abs(math.sin(q[0] - q[1])) <= MIN_START_SINGULARITY:
        fail(f"plant.initial_position_m = {s!r} starts too close to a singularity")
    return q


class SplitMix64:
    """The project's noise generator (core/src/random.rs), so that a seed
    draws the same numbers here."""

    MASK = (1 << 64) - 1

    def __init__(self, seed):
        self.state = seed & self.MASK

    def next_u64(self):
        self.state = (self.state + 0x9E3779B97F4A7C15) & self.MASK
        z = self.state
        z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & self.MASK
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & self.MASK
        return z ^ (z >> 31)

    def next_unit(self):
        return (self.next_u64() >> 11) * (1.0 / (1 << 53))

    def next_gaussian(self):
        u1 = 1.0 - self.next_unit()
        u2 = self.next_unit()
        return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)


def quantise(x, step):
    """`x` rounded to a multiple of `step`, halves away from zero (Rust's
    f64::round; Python's round() would round halves to even)."""
    return math.copysign(math.floor(abs(x) / step + 0.5), x) * step


class MujocoFiveBar:
    """The MuJoCo model and data, mapped to nncomp's coordinates."""

    def __init__(self, setup, options):
        self.setup = setup
        self.substeps = options.substeps
        self.xml = mjcf(setup, options)
        self.model = mujoco.MjModel.from_xml_string(self.xml)
        self.data = mujoco.MjData(self.model)
        self.wall_id = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, "wall")
        self.tool_id = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, "tool")
        self.site_id = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, "tool")
        self.force6 = np.zeros(6)
        self.mass_mj = np.zeros((2, 2))

    def set_state(self, q, dq):
        qpos, qvel = to_mujoco(q, dq)
        self.data.qpos[:] = qpos
        self.data.qvel[:] = qvel
        self.data.qfrc_applied[:] = 0.0
        mujoco.mj_forward(self.model, self.data)

    def state(self):
        return from_mujoco(self.data.qpos, self.data.qvel)

    def step(self, tau):
        """One sample period under the held joint torque `tau` (nncomp's
        coordinates), then the reading's forward pass. False if MuJoCo
        diverged or warned."""
        d = self.data
        d.qfrc_applied[0] = tau[0] + tau[1]
        d.qfrc_applied[1] = tau[1]
        for _ in range(self.substeps):
            mujoco.mj_step(self.model, d)
        mujoco.mj_forward(self.model, d)
        # Any warning (bad acceleration, solver trouble) or a non-finite
        # state: MuJoCo's result cannot be trusted from here on.
        warned = d.warning.number.any()
        finite = math.isfinite(d.qpos[0] + d.qpos[1] + d.qvel[0] + d.qvel[1])
        return finite and not warned

    def contact(self):
        """(lambda, deepest contact distance or None) of the wall-tool pair."""
        d = self.data
        force, deepest = 0.0, None
        for i in range(d.ncon):
            pair = (d.contact.geom1[i], d.contact.geom2[i])
            if set(pair) != {self.wall_id, self.tool_id}:
                continue
            mujoco.mj_contactForce(self.model, d, i, self.force6)
            force += self.force6[0]
            dist = d.contact.dist[i]
            deepest = dist if deepest is None else min(deepest, dist)
        return force, deepest

    def mass_matrix(self):
        """M(q) in nncomp's coordinates (after mj_forward)."""
        mujoco.mj_fullM(self.model, self.data, self.mass_mj)
        return T_Q_INV.T @ self.mass_mj @ T_Q_INV

    def bias(self):
        """C(q, q') q' + g(q) in nncomp's coordinates (after mj_forward)."""
        return T_Q_INV.T @ self.data.qfrc_bias

    def tool_position(self):
        return [float(v) for v in self.data.site_xpos[self.site_id]]


# ---------------------------------------------------------------------------
# The bridge
# ---------------------------------------------------------------------------


class BridgeFault(Exception):
    """MuJoCo's state diverged: fatal."""


class MujocoBridge(wire.Bridge):
    """The contract (wire.Bridge) with a MuJoCo robot behind it: the
    five-bar (`Setup`) or a URDF arm (`ArmSetup`)."""

    name = NAME

    def __init__(self, ports, setup, options):
        watchdog = 0 if options.no_watchdog else setup.watchdog_periods
        self.sim, start = build(setup, options)
        super().__init__(ports, setup.torque_limit_nm, watchdog, setup.hold_periods,
                         period_ns=setup.period_ns, clock=options.clock,
                         joint_count=len(start))
        self.setup = setup
        self.arm = isinstance(setup, ArmSetup)
        self.sim.set_state(start, [0.0] * len(start))
        self.rng = SplitMix64(setup.seed)
        self.previous_q = None
        self.counts["max_penetration_m"] = 0.0
        self.counts["samples_out_of_contact"] = 0
        self.last = self.measure()

    def read_force(self, value):
        """One axis of the force sensor: noise, bias, resolution."""
        s = self.setup
        if s.noise_sigma > 0.0:
            value += s.noise_sigma * self.rng.next_gaussian()
        value += s.force_bias
        if s.force_resolution > 0.0:
            value = quantise(value, s.force_resolution)
        return value

    def measure(self):
        """The sensors at the current sample instant (once per sample), in
        the order of the project's sensors: the force along the normal,
        the encoders, the velocity, then (six-axis) the wrench's axes."""
        s = self.setup
        q_true, dq_true = self.sim.state()
        force_true, deepest = self.sim.contact()
        if deepest is not None:
            self.counts["max_penetration_m"] = max(self.counts["max_penetration_m"], -deepest)
        force = self.read_force(force_true)
        q = tuple(float(v) for v in q_true)
        if s.counts_per_rev:
            step = 2.0 * math.pi / s.counts_per_rev
            q = tuple(quantise(v, step) for v in q)
        if s.velocity == "exact":
            dq = tuple(float(v) for v in dq_true)
        elif self.previous_q is None:
            dq = (0.0,) * len(q)
        else:
            dq = tuple((a - b) / s.period_s for a, b in zip(q, self.previous_q))
        self.previous_q = q
        n = s.normal
        if not self.arm:
            # The five-bar's wrench: lambda n, base frame (its tool frame).
            wrench = (force * n[0], force * n[1], 0.0, 0.0, 0.0, 0.0)
        elif s.force_sensor == "six-axis":
            # What the surface exerts on the tool, in the tool frame: the
            # frictionless contact's lambda n turned by R^T, no moment about
            # the tool point; each axis read; then the controller's own
            # projection at the measured angles, n . R(q) f.
            _, rotation = self.sim.tool_pose()
            true = np.concatenate([rotation.T @ (force_true * np.asarray(n)), np.zeros(3)])
            wrench = tuple(self.read_force(float(v)) for v in true)
            _, measured = self.sim.tool_pose(q)
            force = float(np.asarray(n) @ (measured @ np.asarray(wrench[:3])))
        else:
            # A sensor along the normal only: no wrench (WRENCH_VALID clear),
            # as nncomp-plant's arm.
            wrench = None
        return q, dq, float(force), wrench, deepest is not None

    def reading(self):
        return self.last

    def safe(self):
        """The safe torque: zero or damping, plus the torque that holds an
        arm against gravity where it is (none for the five-bar, whose
        plane is horizontal; docs/SAFETY.md)."""
        dq = self.last[1]
        hold = getattr(self.sim, "gravity", None)
        g = hold() if hold is not None else [0.0] * len(dq)
        if self.setup.safe_torque == "zero":
            return tuple(float(gi) for gi in g)
        return tuple(-self.setup.safe_damping * v + float(gi) for v, gi in zip(dq, g))

    def advance(self, torque):
        if not self.sim.step(torque if torque is not None else self.safe()):
            raise BridgeFault(f"MuJoCo diverged at sample {self.sequence + 1} "
                              f"(t = {(self.sequence + 1) * self.setup.period_s:.3f} s)")
        self.last = self.measure()
        if not self.last[4]:
            self.counts["samples_out_of_contact"] += 1


def build(setup, options):
    """The MuJoCo model of `setup` and the joint state it starts at."""
    if not isinstance(setup, ArmSetup):
        return MujocoFiveBar(setup, options), start_configuration(setup)
    try:
        arm = mujoco_arm.MujocoArm(
            setup.urdf, setup.tool_link, setup.base_link, setup.tool_offset_m,
            setup.gravity_m_s2, setup.point, setup.normal, setup.period_s, options.substeps,
            options.integrator, options.solref, options.solimp, options.tool_radius_m)
        if arm.n != 6:
            fail(f"robot.urdf: a chain of {arm.n} joints; this bridge runs spatial arms of 6 "
                 "(the start of a planar arm, facing_surface's tool x axis, is not "
                 "implemented here)")
        if len(setup.home_q_rad) != arm.n:
            fail(f"robot.home_q_rad has {len(setup.home_q_rad)} values; the chain has "
                 f"{arm.n} joints ({', '.join(arm.joint_names)})")
        start = arm.start_configuration(setup.home_q_rad, setup.tool_orientation,
                                        setup.initial_gap_m)
    except mujoco_arm.ArmError as e:
        fail(str(e))
    return arm, [float(v) for v in start]


def print_states(setup, options, path):
    """--states: M and the bias in nncomp's coordinates, and the tool point,
    for each {"q": [..], "dq": [..]} line of `path` (- for stdin)."""
    sim, start = build(setup, options)
    with (open(path) if path != "-" else sys.stdin) as lines:
        for line in lines:
            if not line.strip():
                continue
            state = json.loads(line)
            sim.set_state(state["q"], state.get("dq", [0.0] * len(start)))
            mass = sim.mass_matrix()
            print(json.dumps({
                "mass_matrix": [[float(v) for v in row] for row in mass],
                "bias": [float(v) for v in sim.bias()],
                "tool_position_m": [float(v) for v in sim.tool_pose()[0]]
                if isinstance(setup, ArmSetup) else sim.tool_position(),
            }))


def print_start(setup, options):
    """--start: the joint state the bridge starts at (`nncomp model --preset
    NAME --start`'s keys where they exist)."""
    sim, start = build(setup, options)
    out = {"start_q_rad": start}
    if isinstance(setup, ArmSetup):
        sim.set_state(start, [0.0] * len(start))
        position, rotation = sim.tool_pose()
        out = {"joints": sim.joint_names, "home_q_rad": list(setup.home_q_rad),
               "start_q_rad": start, "tool_position_m": [float(v) for v in position],
               "tool_rotation": [[float(v) for v in row] for row in rotation]}
    print(json.dumps(out))


def options_parser():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--instance", help="services are nncomp/<instance>/... (required to serve)")
    p.add_argument("--preset", default=DEFAULT_PRESET,
                   help=f"preset to start from (default {DEFAULT_PRESET})")
    p.add_argument("--config", help="TOML file layered over the preset")
    p.add_argument("--clock", choices=("follow", "free-run"),
                   help="who owns the clock (overrides plant.clock)")
    p.add_argument("--no-watchdog", action="store_true",
                   help="turn the command watchdog off (lockstep runs)")
    p.add_argument("--solref", type=float, nargs=2, metavar=("TIMECONST", "DAMPRATIO"),
                   default=DEFAULT_SOLREF,
                   help="MuJoCo solref of the wall contact (default %(default)s, MuJoCo's; "
                   "negative: -stiffness -damping, MuJoCo's direct form)")
    p.add_argument("--solimp", type=float, nargs="+", metavar="V", default=DEFAULT_SOLIMP,
                   help="MuJoCo solimp of the wall contact: dmin dmax width [midpoint power] "
                   "(default %(default)s, MuJoCo's)")
    p.add_argument("--substeps", type=int, default=DEFAULT_SUBSTEPS,
                   help="mj_step calls per sample period (default %(default)s)")
    p.add_argument("--integrator", choices=INTEGRATORS, default=DEFAULT_INTEGRATOR,
                   help="MuJoCo's integrator (default %(default)s)")
    p.add_argument("--tool-radius-m", type=float, default=DEFAULT_TOOL_RADIUS_M,
                   help="radius of the tool's contact sphere, m (default %(default)s)")
    p.add_argument("--commands", type=int, default=0,
                   help="stop after this many commands received (0: no limit)")
    p.add_argument("--timeout", type=float, default=0.0,
                   help="stop after this many seconds (0: no limit)")
    p.add_argument("--states", metavar="FILE",
                   help="print M, the bias and the tool point in nncomp's coordinates for "
                   "each JSON line {\"q\": [..], \"dq\": [..]} of FILE (- for stdin), and exit")
    p.add_argument("--start", action="store_true",
                   help="print the joint state the bridge starts at as JSON, and exit")
    p.add_argument("--print-mjcf", action="store_true", help="print the MJCF model and exit")
    return p


def main():
    parser = options_parser()
    options = parser.parse_args()
    if options.substeps < 1:
        parser.error("--substeps must be >= 1")
    if len(options.solimp) not in (3, 5):
        parser.error("--solimp takes 3 or 5 numbers")
    if len(options.solimp) == 3:
        options.solimp = [*options.solimp, *DEFAULT_SOLIMP[3:]]
    if not (options.tool_radius_m > 0 and math.isfinite(options.tool_radius_m)):
        parser.error("--tool-radius-m must be > 0")
    setup = setup_of(load_experiment(options.preset, options.config))
    options.clock = options.clock or setup.clock
    if options.print_mjcf:
        if isinstance(setup, ArmSetup):
            sim, _ = build(setup, options)
            print(sim.spec.to_xml(), end="")
        else:
            print(mjcf(setup, options), end="")
        return
    if options.states:
        print_states(setup, options, options.states)
        return
    if options.start:
        print_start(setup, options)
        return
    if not options.instance:
        parser.error("--instance is required to serve (or --states, --print-mjcf)")

    wire.check_layouts()
    wire.iox2.set_log_level_from_env_or(wire.iox2.LogLevel.Warn)
    stop = {"now": False}

    def on_signal(signum, _frame):
        stop["now"] = True

    # Before the node exists; the wire module builds it with iceoryx2's
    # signal handling disabled.
    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    deadline_ns = (wire.monotonic_ns() + int(options.timeout * 1e9)
                   if options.timeout > 0 else 0)
    ports = wire.open_ports(options.instance)
    try:
        bridge = MujocoBridge(ports, setup, options)
    except BaseException:
        wire.close_ports(ports)
        raise
    status = 0
    try:
        bridge.log(f"MuJoCo {mujoco.__version__}, {options.integrator} x {options.substeps} "
                   f"per {setup.period_s * 1e3:g} ms, solref {list(options.solref)}, "
                   f"solimp {list(options.solimp)}, {options.clock} clocking")
        try:
            if options.clock == "free-run":
                bridge.run_free_run(options.commands, stop, deadline_ns)
            else:
                bridge.run(options.commands, stop, deadline_ns)
        except BridgeFault as e:
            # The last good state, with FAULT; the joints get nothing more.
            bridge.flags |= wire.STATE_FAULT
            bridge.publish()
            bridge.log(f"fatal: {e}")
            status = 1
    finally:
        wire.close_ports(ports)
    print(json.dumps(bridge.counts), flush=True)
    sys.exit(status)


if __name__ == "__main__":
    main()
