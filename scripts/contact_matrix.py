#!/usr/bin/env python3
"""The robust presets against every contact the project checks them on.

Runs robust-case1 and robust-case2, NN on and off, 12 s, errors over
[6, 12] s, on

- the project's compliant wall (`nncomp sim`) at 1e4, 1e5 and 1e6 N/m
  (`[plant.contact] stiffness_n_per_m` in a `--config` overlay), and
- the MuJoCo bridge (examples/mujoco_bridge.py) at its default contact,
  through `nncomp run --lockstep --bridge`,

and prints one row per run: position and force error RMS, the force peak,
contacts made and lost, and the two ratios the robust presets are held to
(force error against the same preset's compliant-wall-1e5 figure, NN on;
NN off over NN on in position). `--overlay FILE` layers one more TOML file
over each run (after the stiffness), to try a change on all of them;
`--json FILE` writes the rows.

    cargo build --release --bins
    python3 scripts/contact_matrix.py                     # the whole matrix
    python3 scripts/contact_matrix.py --walls 1e5 mujoco  # a part of it

Needs `pip install iceoryx2==0.10.0 mujoco==4.1.0` for the MuJoCo rows.
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TARGET = os.environ.get("CARGO_TARGET_DIR", os.path.join(ROOT, "target"))
NNCOMP = os.path.join(TARGET, "release", "nncomp")
BRIDGE = "python3 examples/mujoco_bridge.py --no-watchdog"
PRESETS = ("robust-case1", "robust-case2")
WALLS = ("1e4", "1e5", "1e6", "mujoco")


def overlay_file(directory, wall, extra):
    """The --config file of one run: the wall's stiffness, then `extra`."""
    text = ""
    if wall != "mujoco":
        text += f"[plant.contact]\nstiffness_n_per_m = {float(wall)!r}\n"
    if extra:
        with open(extra, encoding="utf-8") as f:
            extra_text = f.read()
        text = merge(text, extra_text)
    path = os.path.join(directory, f"overlay-{wall}.toml")
    with open(path, "w", encoding="utf-8") as f:
        f.write(text)
    return path


def merge(first, second):
    """Two TOML texts as one, the second's keys winning (tomllib in, text out)."""
    import tomllib

    def deep(a, b):
        for k, v in b.items():
            if isinstance(v, dict) and isinstance(a.get(k), dict):
                deep(a[k], v)
            else:
                a[k] = v
        return a

    table = deep(tomllib.loads(first), tomllib.loads(second))
    return dump(table)


def dump(table, prefix=""):
    """A nested dict of scalars and lists as TOML text."""
    def value(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, str):
            return json.dumps(v)
        if isinstance(v, list):
            return "[" + ", ".join(value(x) for x in v) + "]"
        return repr(v)

    lines = [f"{k} = {value(v)}" for k, v in table.items() if not isinstance(v, dict)]
    out = ""
    if prefix and lines:
        out += f"[{prefix}]\n"
    out += "".join(line + "\n" for line in lines)
    for k, v in table.items():
        if isinstance(v, dict):
            out += dump(v, f"{prefix}.{k}" if prefix else k)
    return out


def run(preset, wall, nn, config, duration):
    common = ["--preset", preset, "--config", config, "--from", "6", "--json",
              "--duration", str(duration)]
    if not nn:
        common.append("--no-nn")
    if wall == "mujoco":
        cmd = [NNCOMP, "run", "--lockstep", *common, "--bridge", BRIDGE]
    else:
        cmd = [NNCOMP, "sim", *common]
    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    try:
        summary = json.loads(done.stdout)
    except json.JSONDecodeError:
        summary = {}
    summary["_status"] = done.returncode
    if done.returncode != 0:
        summary["_stderr"] = done.stderr.strip().splitlines()[-3:]
    return summary


def pick(summary, *keys):
    """The first of `keys` found in `summary` or in its `controller` part."""
    for where in (summary, summary.get("controller", {}), summary.get("summary", {})):
        if isinstance(where, dict):
            for k in keys:
                if k in where:
                    return where[k]
    return None


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--presets", nargs="+", default=PRESETS)
    p.add_argument("--walls", nargs="+", default=WALLS, choices=WALLS)
    p.add_argument("--overlay", help="one more TOML file layered over every run")
    p.add_argument("--duration", type=float, default=12.0)
    p.add_argument("--json", help="write the rows to this file")
    options = p.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as directory:
        for preset in options.presets:
            for wall in options.walls:
                config = overlay_file(directory, wall, options.overlay)
                for nn in (True, False):
                    s = run(preset, wall, nn, config, options.duration)
                    row = {
                        "preset": preset, "wall": wall, "nn": nn,
                        "status": s["_status"],
                        "position_mm": 1e3 * (pick(s, "position_error_rms_m") or float("nan")),
                        "force_n": pick(s, "force_error_rms_n"),
                        "peak_n": pick(s, "force_peak_n"),
                        "made": pick(s, "contacts_made"),
                        "lost": pick(s, "contacts_lost"),
                    }
                    if s["_status"] != 0:
                        row["error"] = s.get("_stderr")
                    rows.append(row)
                    print(json.dumps(row), file=sys.stderr, flush=True)
    reference = {(r["preset"]): r["force_n"] for r in rows
                 if r["wall"] == "1e5" and r["nn"] and r["force_n"] is not None}
    print("| preset | wall | NN | position error RMS | force error RMS | x 1e5 | peak | made / lost | off / on |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for r in rows:
        ref = reference.get(r["preset"])
        ratio = f"{r['force_n'] / ref:.2f}" if ref and r["force_n"] is not None else ""
        gain = ""
        if not r["nn"]:
            on = next((x for x in rows if x["preset"] == r["preset"] and x["wall"] == r["wall"] and x["nn"]), None)
            if on and on["position_mm"]:
                gain = f"{r['position_mm'] / on['position_mm']:.2f}"
        force = f"{r['force_n']:.3f} N" if r["force_n"] is not None else f"exit {r['status']}"
        peak = f"{r['peak_n']:.2f} N" if r["peak_n"] is not None else ""
        print(f"| {r['preset']} | {r['wall']} | {'on' if r['nn'] else 'off'} | {r['position_mm']:.3f} mm | "
              f"{force} | {ratio} | {peak} | {r['made']} / {r['lost']} | {gain} |")
    if options.json:
        with open(options.json, "w", encoding="utf-8") as f:
            json.dump(rows, f, indent=1)


if __name__ == "__main__":
    main()
