#!/usr/bin/env python3
"""The quantities of `nncomp model --json` at many states, computed by
Pinocchio (PyPI `pin`), the field's reference library, for
tests/urdf_pinocchio.rs to compare with nncomp's.

    pinocchio_model.py --urdf FILE --base-link NAME --tool-link NAME
                       [--tool-offset x,y,z] [--gravity x,y,z] --states FILE
    pinocchio_model.py --robots-dir

reads one JSON object {"q": [...], "dq": [...]} per line of the states file
(joint order: the chain's movable joints from base to tool, as nncomp has
them) and prints one JSON object per state with nncomp's keys: joints,
mass_matrix, bias, gravity, tool_position_m, tool_rotation, jacobian,
jacobian_dot_qdot, all in the base link's frame. `--robots-dir` prints the
directory of example-robot-data's URDFs and the two packages' versions.

Written from Pinocchio's own API, independently of nncomp's code:

- the full model from the URDF (`buildModelFromUrdf`: no meshes are read);
  every joint that is not on the path from the base link's body to the
  tool link's body is locked at the neutral configuration
  (`buildReducedModel`): a gripper's fingers, the joints above the base;
- continuous joints have nq = 2 (cos q, sin q), nv = 1;
- links are looked up as BODY frames (a joint and a link may share a name;
  buildReducedModel looks a joint's frame up by name alone, and then fails
  with "Several frames match" or drops the link's frame, so such joints and
  their frames are renamed NAME#joint first, and named back on output);
- the tool point is a frame added at the tool link's frame times the
  offset; results in the world frame are turned into the base link's
  frame, and gravity given in the base frame is turned into the world's.
"""

import argparse
import glob
import importlib.metadata
import json
import os
import sys
import sysconfig

import numpy as np
import pinocchio as pin


def robots_dir():
    """example-robot-data's robots/ directory (the wheel installs it under
    site-packages/cmeel.prefix/share/)."""
    roots = {sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]}
    roots.update(p for p in sys.path if p.endswith("site-packages"))
    for root in sorted(roots):
        for d in glob.glob(os.path.join(root, "cmeel.prefix/share/example-robot-data/robots")):
            return d
    raise SystemExit("example-robot-data's robots/ directory not found under site-packages")


def vector(text):
    values = [float(v) for v in text.split(",")]
    if len(values) != 3:
        raise argparse.ArgumentTypeError(f"expected x,y,z, got {text!r}")
    return np.array(values)


SHARED_NAME_SUFFIX = "#joint"


def reduced_model(urdf, base_link, tool_link, tool_offset):
    full = pin.buildModelFromUrdf(urdf)
    bodies = {f.name for f in full.frames if f.type == pin.BODY}
    for i, f in enumerate(full.frames):
        if f.type != pin.BODY and f.name in bodies:
            renamed = full.frames[i]
            renamed.name = f.name + SHARED_NAME_SUFFIX
            full.frames[i] = renamed
    for j in range(full.njoints):
        if full.names[j] in bodies:
            full.names[j] = full.names[j] + SHARED_NAME_SUFFIX
    for name in (base_link, tool_link):
        if not full.existFrame(name, pin.BODY):
            raise SystemExit(f"no BODY frame {name!r} in {urdf}")
    base_joint = full.frames[full.getFrameId(base_link, pin.BODY)].parentJoint
    tool_joint = full.frames[full.getFrameId(tool_link, pin.BODY)].parentJoint
    above_base = set()
    j = base_joint
    while True:
        above_base.add(j)
        if j == 0:
            break
        j = full.parents[j]
    chain = []
    j = tool_joint
    while j not in above_base:
        chain.append(j)
        j = full.parents[j]
    if j != base_joint:
        raise SystemExit(f"{tool_link} is not below {base_link}")
    lock = [j for j in range(1, full.njoints) if j not in chain]
    model = pin.buildReducedModel(full, lock, pin.neutral(full)) if lock else full
    tool = model.frames[model.getFrameId(tool_link, pin.BODY)]
    offset = pin.SE3(np.eye(3), tool_offset)
    frame = pin.Frame("nncomp_tool_point", tool.parentJoint, model.getFrameId(tool_link, pin.BODY),
                      tool.placement * offset, pin.FrameType.OP_FRAME)
    tool_frame = model.addFrame(frame)
    return model, model.getFrameId(base_link, pin.BODY), tool_frame


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots-dir", action="store_true")
    parser.add_argument("--urdf")
    parser.add_argument("--base-link")
    parser.add_argument("--tool-link")
    parser.add_argument("--tool-offset", type=vector, default=np.zeros(3))
    parser.add_argument("--gravity", type=vector, default=np.array([0.0, 0.0, -9.81]))
    parser.add_argument("--states")
    args = parser.parse_args()
    if args.robots_dir:
        print(json.dumps({
            "robots_dir": robots_dir(),
            "pin": importlib.metadata.version("pin"),
            "example-robot-data": importlib.metadata.version("example-robot-data"),
        }))
        return
    if not (args.urdf and args.base_link and args.tool_link and args.states):
        parser.error("--urdf, --base-link, --tool-link and --states are needed")

    model, base_frame, tool_frame = reduced_model(
        args.urdf, args.base_link, args.tool_link, args.tool_offset)
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    world_base = data.oMf[base_frame].copy()  # fixed: everything above it is locked
    base_world = world_base.inverse()
    rotation_bw = base_world.rotation
    model.gravity = pin.Motion(world_base.rotation @ args.gravity, np.zeros(3))
    joints = [model.names[j].removesuffix(SHARED_NAME_SUFFIX) for j in range(1, model.njoints)]
    zero_v = np.zeros(model.nv)

    out = sys.stdout
    with open(args.states) as states:
        for line in states:
            state = json.loads(line)
            q_in, dq = np.array(state["q"]), np.array(state["dq"])
            if len(q_in) != model.nv or len(dq) != model.nv:
                raise SystemExit(f"a state has {len(q_in)} values, the model {model.nv} joints")
            q = np.zeros(model.nq)
            for j in range(1, model.njoints):
                joint = model.joints[j]
                x = q_in[joint.idx_v]
                if joint.nq == 2:  # continuous: (cos, sin)
                    q[joint.idx_q:joint.idx_q + 2] = (np.cos(x), np.sin(x))
                else:
                    q[joint.idx_q] = x
            m = pin.crba(model, data, q)
            m = np.triu(m) + np.triu(m, 1).T  # crba fills the upper triangle
            bias = pin.rnea(model, data, q, dq, zero_v).copy()
            gravity = pin.computeGeneralizedGravity(model, data, q).copy()
            pin.forwardKinematics(model, data, q, dq, zero_v)
            pin.updateFramePlacements(model, data)
            accel = pin.getFrameClassicalAcceleration(
                model, data, tool_frame, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
            pose = base_world * data.oMf[tool_frame]
            jac = pin.computeFrameJacobian(
                model, data, q, tool_frame, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
            jac = np.vstack([rotation_bw @ jac[:3], rotation_bw @ jac[3:]])
            jdq = np.concatenate([rotation_bw @ accel.linear, rotation_bw @ accel.angular])
            out.write(json.dumps({
                "joints": joints,
                "mass_matrix": m.tolist(),
                "bias": bias.tolist(),
                "gravity": gravity.tolist(),
                "tool_position_m": pose.translation.tolist(),
                "tool_rotation": pose.rotation.tolist(),
                "jacobian": jac.tolist(),
                "jacobian_dot_qdot": jdq.tolist(),
            }))
            out.write("\n")


if __name__ == "__main__":
    main()
