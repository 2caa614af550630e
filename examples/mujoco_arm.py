"""A URDF arm on a plane, simulated by MuJoCo: the model behind
examples/mujoco_bridge.py for `[robot] model = "urdf"` (the UR5 of
presets/ur5-table.toml, or any serial arm).

The URDF in MuJoCo
------------------
MuJoCo reads URDF itself (`mujoco.MjSpec.from_string`); this module only
prepares the text and edits the spec, so that MuJoCo's model is the
project's (docs/ROBOTS.md, "What is supported"):

- `<visual>` and `<collision>` elements are removed before MuJoCo sees the
  text: the project reads neither (no mesh is ever opened), and nothing
  but the tool and the surface may collide;
- `fusestatic` is off, so that a link behind a fixed joint (the UR5's
  `tool0`, behind `tool0_fixed_joint`) stays a body of its own, massless
  as the URDF has it, and the tool point can be placed in its frame;
- every joint's limit, damping, friction loss and armature is cleared:
  the project's model is the rigid-body dynamics alone (`<limit>` and
  `<dynamics>` are not read there either);
- gravity is `[robot] gravity_m_s2`, in the base frame, which is MuJoCo's
  world frame: the base link must be the URDF's root (MuJoCo welds it to
  the world at the origin; checked);
- the chain is the movable joints on the path from the root to
  `tool_link`, base to tool; a movable joint off that path (which the
  project locks at q = 0) is refused, as is any joint MuJoCo would give
  more than one coordinate. MuJoCo orders its joints by the body tree,
  which for a serial chain is base to tool; the bridge maps each of its
  joints by name anyway, so `q[i]` is always the project's joint `i`.

The tool and the surface
------------------------
A site and a sphere of radius `r` (`--tool-radius-m`, massless: density 0)
sit at `tool_offset_m` in the tool link's frame. The `[surface]` plane is
a MuJoCo plane geom through `point - r n`, z axis along the unit normal `n`,
in an explicit contact pair with the sphere (frictionless, condim 1; the
options' solref and solimp). MuJoCo's contact distance is then exactly the
project's `Phi(q) = n . (p_tool - point)`. Nothing else collides.

The start
---------
The project starts a run at rest where `core/src/model/constrained_arm.rs`
puts it: `facing_surface` (for `tool_orientation = "normal"`: the tool's z
axis turned onto `-n` by the smallest rotation, `R_ref = rot(z_home, -n)
R_home`, a half turn about the home's x axis if z points straight out; the
tool point moved onto the plane along `n`, its in-plane position that of
`home_q_rad`), then `with_home_off_surface` (`[plant] initial_gap_m` along
`n`, same orientation and in-plane position), each the inverse kinematics
seeded at the previous configuration. `start_configuration` solves the
same two poses by Newton's method on MuJoCo's own kinematics (`mj_jacSite`);
`tests/mujoco_ur5.rs` checks it against `nncomp model --preset ... --start`
(the Rust start) within 1e-9 rad. `tool_orientation = "home"` keeps the
home's orientation and, with no gap, `home_q_rad` itself, as the project
does.
"""

import math
import os
import xml.etree.ElementTree as ET

import numpy as np

import mujoco

HERE = os.path.dirname(os.path.abspath(__file__))
ROBOT_DIR = os.path.join(HERE, os.pardir, "presets", "robots")
BUILTIN = "builtin:"
MOVABLE = ("revolute", "continuous", "prismatic")
ONE_COORDINATE = ("revolute", "continuous", "prismatic", "fixed")
# Newton's method for the start: a pose error below this (m, rad) is
# converged; at most this many steps.
IK_TOLERANCE = 1e-14
IK_MAX_ITERATIONS = 100
# Below this |z x -n| the tool's z axis is taken as parallel to -n (none) or
# anti-parallel (a half turn), as nalgebra's rotation_between decides.
PARALLEL = 1e-15


class ArmError(Exception):
    """A URDF this bridge cannot represent as the project's model, or a
    start it cannot reach; the message names the key."""


def urdf_text(urdf):
    """The text of `[robot] urdf`: `builtin:NAME` is presets/robots/NAME.urdf,
    anything else a path (already resolved against its file's directory)."""
    path = (os.path.join(ROBOT_DIR, urdf[len(BUILTIN):] + ".urdf")
            if urdf.startswith(BUILTIN) else urdf)
    try:
        with open(path, encoding="utf-8") as f:
            return f.read()
    except OSError as e:
        raise ArmError(f"robot.urdf = {urdf!r} does not load: {e}") from e


def chain_of(root, base_link, tool_link):
    """The URDF's joints from the base link to `tool_link` (base first),
    after checking what the project's model would do the same way."""
    joints = {}
    parent_of = {}
    for j in root.findall("joint"):
        name, kind = j.get("name"), j.get("type")
        parent, child = j.find("parent").get("link"), j.find("child").get("link")
        if kind not in ONE_COORDINATE:
            raise ArmError(f"robot.urdf: joint {name!r} is {kind}: not a one-coordinate joint")
        joints[name] = (kind, parent, child)
        parent_of[child] = name
    links = [link.get("name") for link in root.findall("link")]
    roots = [link for link in links if link not in parent_of]
    if len(roots) != 1:
        raise ArmError(f"robot.urdf has {len(roots)} root links ({', '.join(roots)})")
    if base_link and base_link != roots[0]:
        raise ArmError(f"robot.base_link = {base_link!r}: this bridge takes the URDF's root "
                       f"({roots[0]!r}), whose frame is MuJoCo's world")
    if tool_link not in links:
        raise ArmError(f"robot.tool_link = {tool_link!r} is not a link of the URDF")
    path = []
    link = tool_link
    while link in parent_of:
        name = parent_of[link]
        path.append(name)
        link = joints[name][1]
    path.reverse()
    movable = [n for n in path if joints[n][0] in MOVABLE]
    off_chain = sorted(n for n, (kind, _, _) in joints.items()
                       if kind in MOVABLE and n not in movable)
    if off_chain:
        raise ArmError(f"robot.urdf: movable joints off the chain to {tool_link!r} "
                       f"({', '.join(off_chain)}): the project locks them at 0, this "
                       "bridge does not")
    return roots[0], movable, {n: joints[n][0] for n in movable}


def without_geometry(text):
    """The URDF with its <visual> and <collision> elements removed."""
    root = ET.fromstring(text)
    for link in root.findall("link"):
        for tag in ("visual", "collision"):
            for element in link.findall(tag):
                link.remove(element)
    return root, ET.tostring(root, encoding="unicode")


def rotation_between(a, b):
    """The smallest rotation taking direction `a` to `b` (nalgebra's
    Rotation3::rotation_between), or None when they are opposite."""
    a = a / np.linalg.norm(a)
    b = b / np.linalg.norm(b)
    axis = np.cross(a, b)
    s = np.linalg.norm(axis)
    if s <= PARALLEL:
        return np.eye(3) if a @ b > 0.0 else None
    return axis_angle(axis / s, math.acos(max(-1.0, min(1.0, a @ b))))


def axis_angle(axis, angle):
    """Rodrigues' formula: the rotation by `angle` about the unit `axis`."""
    k = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]],
                  [-axis[1], axis[0], 0.0]])
    return np.eye(3) + math.sin(angle) * k + (1.0 - math.cos(angle)) * (k @ k)


def rotation_vector(r):
    """log(R) as a vector (angle times axis), for rotations short of pi."""
    w = 0.5 * np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    s = np.linalg.norm(w)
    c = 0.5 * (np.trace(r) - 1.0)
    angle = math.atan2(s, c)
    return w if s < 1e-300 else w * (angle / s)


class MujocoArm:
    """The URDF arm and its plane in MuJoCo, in the project's joint order.

    `urdf`: `[robot] urdf`; `tool_link`, `base_link`, `tool_offset_m`,
    `gravity_m_s2`: `[robot]`'s; `point`, `normal`: `[surface]` (3-vectors,
    the normal unit); `period_s`: T; `substeps`, `integrator`, `solref`,
    `solimp`, `radius`: the bridge's options."""

    def __init__(self, urdf, tool_link, base_link, tool_offset_m, gravity_m_s2, point, normal,
                 period_s, substeps, integrator, solref, solimp, radius):
        root, text = without_geometry(urdf_text(urdf))
        base, self.joint_names, kinds = chain_of(root, base_link, tool_link)
        self.n = len(self.joint_names)
        self.point = np.asarray(point, dtype=float)
        self.normal = np.asarray(normal, dtype=float)
        self.substeps = substeps
        spec = mujoco.MjSpec.from_string(text)
        spec.compiler.fusestatic = False
        spec.option.timestep = period_s / substeps
        spec.option.gravity = list(gravity_m_s2)
        spec.option.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{integrator.upper()}")
        spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_AUTORESET
        for j in spec.joints:
            j.limited = mujoco.mjtLimited.mjLIMITED_FALSE
            # (MuJoCo 4's damping is a polynomial: every coefficient 0.)
            j.armature = 0.0
            j.damping = np.zeros_like(j.damping)
            j.frictionloss = 0.0
        tool = spec.body(tool_link)
        offset = [float(v) for v in tool_offset_m]
        tool.add_site(name="tool", pos=offset)
        tool.add_geom(name="tool", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[radius, 0, 0],
                      pos=offset, density=0.0, contype=0, conaffinity=0)
        wall = self.point - radius * self.normal
        plane = spec.worldbody.add_geom(name="wall", type=mujoco.mjtGeom.mjGEOM_PLANE,
                                        size=[1.0, 1.0, 0.05], pos=list(wall), contype=0,
                                        conaffinity=0)
        plane.alt.zaxis = list(self.normal)
        spec.add_pair(geomname1="wall", geomname2="tool", condim=1, solref=list(solref),
                      solimp=list(solimp))
        self.spec = spec
        self.model = spec.compile()
        m = self.model
        base_id = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, base)
        if base_id < 0 or m.body_parentid[base_id] != 0 or np.abs(m.body_pos[base_id]).max() != 0.0 or \
                np.abs(m.body_quat[base_id] - (1.0, 0.0, 0.0, 0.0)).max() != 0.0:
            raise ArmError("robot.urdf: MuJoCo did not put the base link at its world origin")
        self.qpos_index = []
        self.dof_index = []
        for name in self.joint_names:
            jid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)
            want = (mujoco.mjtJoint.mjJNT_SLIDE if kinds[name] == "prismatic"
                    else mujoco.mjtJoint.mjJNT_HINGE)
            if jid < 0 or m.jnt_type[jid] != want:
                raise ArmError(f"robot.urdf: MuJoCo has no {kinds[name]} joint {name!r}")
            self.qpos_index.append(m.jnt_qposadr[jid])
            self.dof_index.append(m.jnt_dofadr[jid])
        if m.njnt != self.n or m.nv != self.n:
            raise ArmError(f"robot.urdf: MuJoCo has {m.njnt} joints, the chain {self.n}")
        self.data = mujoco.MjData(m)
        self.scratch = mujoco.MjData(m)
        self.wall_id = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "wall")
        self.tool_id = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "tool")
        self.site_id = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "tool")
        self.force6 = np.zeros(6)
        self.full_mass = np.zeros((m.nv, m.nv))
        self.applied = np.zeros(m.nv)

    # --- state -----------------------------------------------------------

    def set_state(self, q, dq):
        d = self.data
        d.qpos[self.qpos_index] = q
        d.qvel[self.dof_index] = dq
        d.qfrc_applied[:] = 0.0
        mujoco.mj_forward(self.model, d)

    def state(self):
        """(q, q'), the project's joint order."""
        return self.data.qpos[self.qpos_index].copy(), self.data.qvel[self.dof_index].copy()

    def step(self, tau):
        """One sample period under the held joint torques `tau`, then the
        reading's forward pass. False if MuJoCo diverged or warned."""
        d = self.data
        self.applied[self.dof_index] = tau
        d.qfrc_applied[:] = self.applied
        for _ in range(self.substeps):
            mujoco.mj_step(self.model, d)
        mujoco.mj_forward(self.model, d)
        warned = d.warning.number.any()
        return bool(np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all() and not warned)

    def contact(self):
        """(lambda, deepest contact distance or None) of the wall-tool pair:
        the normal force (positive: the wall pushes the tool out)."""
        d = self.data
        force, deepest = 0.0, None
        for i in range(d.ncon):
            if {d.contact.geom1[i], d.contact.geom2[i]} != {self.wall_id, self.tool_id}:
                continue
            mujoco.mj_contactForce(self.model, d, i, self.force6)
            force += self.force6[0]
            dist = d.contact.dist[i]
            deepest = dist if deepest is None else min(deepest, dist)
        return force, deepest

    # --- the model, in the project's joint order (after set_state) ------

    def mass_matrix(self):
        mujoco.mj_fullM(self.model, self.data, self.full_mass)
        return self.full_mass[np.ix_(self.dof_index, self.dof_index)].copy()

    def bias(self):
        """C(q, q') q' + g(q): MuJoCo's qfrc_bias (its RNE with gravity)."""
        return self.data.qfrc_bias[self.dof_index].copy()

    def gravity(self):
        """g(q) at the current angles: MuJoCo's qfrc_bias at rest, in the
        scratch data (the torque that holds the arm where it is, which the
        bridge adds to its safe torque, as nncomp-plant's arm does)."""
        s = self.scratch
        s.qpos[:] = self.data.qpos
        s.qvel[:] = 0.0
        mujoco.mj_forward(self.model, s)
        return s.qfrc_bias[self.dof_index].copy()

    def tool_pose(self, q=None):
        """(tool point, tool link's rotation) in the base frame, at the
        current state or at `q`."""
        d = self.data
        if q is not None:
            d = self.scratch
            d.qpos[self.qpos_index] = q
            mujoco.mj_kinematics(self.model, d)
        return d.site_xpos[self.site_id].copy(), d.site_xmat[self.site_id].reshape(3, 3).copy()

    def tool_jacobian(self, q):
        """The tool point's 6 x N Jacobian (linear, then angular; base axes)."""
        d = self.scratch
        d.qpos[self.qpos_index] = q
        mujoco.mj_kinematics(self.model, d)
        mujoco.mj_comPos(self.model, d)
        jp = np.zeros((3, self.model.nv))
        jr = np.zeros((3, self.model.nv))
        mujoco.mj_jacSite(self.model, d, jp, jr, self.site_id)
        return np.vstack([jp, jr])[:, self.dof_index]

    # --- the start -------------------------------------------------------

    def solve_pose(self, seed, p_target, r_target):
        """q near `seed` with the tool at `p_target`, rotation `r_target`:
        Newton's method on [p - p_t; log(R R_t^T)]."""
        q = np.array(seed, dtype=float)
        for _ in range(IK_MAX_ITERATIONS):
            p, r = self.tool_pose(q)
            error = np.concatenate([p - p_target, rotation_vector(r @ r_target.T)])
            if np.abs(error).max() <= IK_TOLERANCE:
                return q
            q = q - np.linalg.solve(self.tool_jacobian(q), error)
        p, r = self.tool_pose(q)
        error = np.concatenate([p - p_target, rotation_vector(r @ r_target.T)])
        if np.abs(error).max() <= 1e-12:
            return q
        raise ArmError("robot.home_q_rad: no configuration near home puts the tool on the "
                       "surface as the project's start")

    def start_configuration(self, home, orientation, gap_m):
        """Where the project starts the arm (module docs): facing_surface,
        then with_home_off_surface."""
        home = np.asarray(home, dtype=float)
        n = self.normal
        p_home, r_home = self.tool_pose(home)
        if orientation == "home":
            if gap_m == 0.0:
                return home
            r_ref, q = r_home, home
        else:
            turn = rotation_between(r_home[:, 2], -n)
            if turn is None:
                x = r_home[:, 0]
                turn = axis_angle(x / np.linalg.norm(x), math.pi)
            r_ref = turn @ r_home
            on_plane = p_home - n * (n @ (p_home - self.point))
            q = self.solve_pose(home, on_plane, r_ref)
            if gap_m == 0.0:
                return q
        p, _ = self.tool_pose(q)
        off = p - n * (n @ (p - self.point)) + gap_m * n
        return self.solve_pose(q, off, r_ref)
