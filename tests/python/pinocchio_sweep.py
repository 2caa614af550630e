#!/usr/bin/env python3
"""Every serial chain of every URDF that example-robot-data ships, through
`nncomp model --states` and tests/python/pinocchio_model.py: a wider net
than tests/urdf_pinocchio.rs (which checks five chains at 1000 states in
the test suite), run by hand, a few minutes (docs/ROBOTS.md has its last
result).

    python3 tests/python/pinocchio_sweep.py [--nncomp target/release/nncomp] [--states 50]

A chain is: the URDF's root link as the base, a link (a BODY frame) as the
tool, 2 to 7 one-coordinate joints on the path (a floating or planar root
joint, which buildModelFromUrdf does not add, is not among them); one
chain per distinct joint path. Prints one line per chain and a summary;
exits 1 if any chain disagrees beyond 1e-9 relative and 1e-12 absolute.
"""

import argparse
import glob
import json
import os
import random
import subprocess
import sys
import tempfile

import numpy as np
import pinocchio as pin

HERE = os.path.dirname(os.path.abspath(__file__))
SCRIPT = os.path.join(HERE, "pinocchio_model.py")


def robots_dir():
    out = subprocess.run([sys.executable, SCRIPT, "--robots-dir"], check=True,
                         capture_output=True, text=True)
    return json.loads(out.stdout)["robots_dir"]


def chains(urdf):
    """(root link, tool link, joint count) per distinct joint path."""
    model = pin.buildModelFromUrdf(urdf)
    root = next(f.name for f in model.frames if f.type == pin.BODY and f.parentJoint == 0)
    seen = set()
    for f in model.frames:
        if f.type != pin.BODY:
            continue
        path, j = [], f.parentJoint
        while j != 0:
            path.append(j)
            j = model.parents[j]
        if 2 <= len(path) <= 7 and all(model.joints[k].nv == 1 for k in path) \
                and tuple(path) not in seen:
            seen.add(tuple(path))
            yield root, f.name, len(path)


def compare(lines_a, lines_b):
    worst, outside = 0.0, 0
    for la, lb in zip(lines_a, lines_b):
        a, b = json.loads(la), json.loads(lb)
        if a["joints"] != b["joints"]:
            return None, f"joint order differs: {a['joints']} / {b['joints']}"
        for key in a:
            if key == "joints":
                continue
            x, y = np.ravel(np.array(a[key], float)), np.ravel(np.array(b[key], float))
            e = np.abs(x - y)
            worst = max(worst, float(e.max()))
            outside += int(np.sum(~((e <= 1e-12) | (e <= 1e-9 * np.abs(y)))))
    return worst, outside


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--nncomp", default=os.path.join(HERE, "../../target/release/nncomp"))
    parser.add_argument("--states", type=int, default=50)
    args = parser.parse_args()
    robots = robots_dir()
    rng = random.Random(3)
    agree = disagree = 0
    worst_all = 0.0
    refused = {}
    with tempfile.TemporaryDirectory() as tmp:
        states_file = os.path.join(tmp, "states.jsonl")
        files = sorted(glob.glob(os.path.join(robots, "*/urdf/*.urdf"))
                       + glob.glob(os.path.join(robots, "*/robots/*.urdf")))
        for urdf in files:
            name = os.path.relpath(urdf, robots)
            try:
                found = list(chains(urdf))
            except Exception as e:  # Pinocchio cannot load it either
                refused[name] = f"Pinocchio: {str(e).strip().splitlines()[-1][-120:]}"
                continue
            for root, tool, n in found:
                with open(states_file, "w") as f:
                    for _ in range(args.states):
                        f.write(json.dumps({"q": [rng.uniform(-3, 3) for _ in range(n)],
                                            "dq": [rng.uniform(-3, 3) for _ in range(n)]}) + "\n")
                common = ["--urdf", urdf, "--base-link", root, "--tool-link", tool,
                          "--states", states_file]
                ours = subprocess.run([args.nncomp, "model"] + common, capture_output=True, text=True)
                if ours.returncode != 0:
                    refused[name] = f"nncomp: {ours.stderr.strip().rsplit('`: ', 1)[-1][:160]}"
                    break
                theirs = subprocess.run([sys.executable, SCRIPT] + common, check=True,
                                        capture_output=True, text=True)
                worst, outside = compare(ours.stdout.splitlines(), theirs.stdout.splitlines())
                ok = worst is not None and outside == 0
                agree += ok
                disagree += not ok
                if worst is not None:
                    worst_all = max(worst_all, worst)
                print(f"{'ok  ' if ok else 'FAIL'} {name}: {root} -> {tool}, {n} joints, "
                      f"worst {worst if worst is None else f'{worst:.2e}'}, outside {outside}")
    print(f"\n{agree} chains agree, {disagree} disagree, worst absolute error {worst_all:.2e}; "
          f"{len(files)} URDFs, {len(refused)} not loaded:")
    for name, why in sorted(refused.items()):
        print(f"  {name}: {why}")
    sys.exit(1 if disagree else 0)


if __name__ == "__main__":
    main()
