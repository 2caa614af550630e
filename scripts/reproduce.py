#!/usr/bin/env python3
"""Regenerates the tables of docs/REPRODUCTION.md from `nncomp sim --json`.

Usage: cargo build --release && python3 scripts/reproduce.py > /tmp/tables.md
Every number is the RMS over [6 s, 12 s] of a 12 s run at T = 1 ms.
"""
import json
import re
import os
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
NNCOMP = os.path.join(ROOT, "target", "release", "nncomp")
FROM = "6"


def sim(preset, overlay="", nn=True):
    with tempfile.NamedTemporaryFile("w", suffix=".toml", delete=False) as f:
        f.write(overlay)
        path = f.name
    try:
        args = [NNCOMP, "sim", "--preset", preset, "--config", path, "--from", FROM, "--json"]
        if not nn:
            args.append("--no-nn")
        done = subprocess.run(args, capture_output=True, text=True)
        if done.returncode != 0:
            return {"stopped": done.stderr.strip().removeprefix("nncomp: ")}
        return json.loads(done.stdout)
    finally:
        os.unlink(path)


def stopped_at(s):
    """`stopped at t = ... s (why)` for a run that ended on a fault, else None."""
    if "stopped" not in s:
        return None
    text = s["stopped"]
    t = re.search(r"at t = ([0-9.]+) s", text)
    why = "singular" if "singular" in text else "diverged" if "diverged" in text else "fault"
    return f"stopped at {float(t.group(1)):.3f} s ({why})" if t else f"stopped ({why})"


def mm(s, key="position_error_rms_m"):
    return stopped_at(s) or f"{s[key] * 1e3:.3f}"


def newton(s, key="force_error_rms_n"):
    return stopped_at(s) or f"{s[key]:.4f}"


def ratio(off, on):
    if stopped_at(off) or stopped_at(on):
        return "-"
    return f"{off['position_error_rms_m'] / on['position_error_rms_m']:.2f}x"


def row(cells):
    print("| " + " | ".join(cells) + " |")


def header(cells):
    row(cells)
    row(["---"] * len(cells))


def eight_runs():
    print("### The eight runs\n")
    header(["preset", "NN", "e_p rms [mm]", "e_p max [mm]", "force rms [N]", "force max [N]",
            "s rms [m/s]", "drift max [m]", "weight norm", "frozen"])
    for case in (1, 2):
        for kind in ("paper", "tuned"):
            for nn in (True, False):
                s = sim(f"{kind}-case{case}", nn=nn)
                row([f"{kind}-case{case}", "on" if nn else "off", mm(s), mm(s, "position_error_max_m"),
                     newton(s), newton(s, "force_error_max_n"), f"{s['s_rms']:.4f}",
                     f"{s['constraint_drift_max_m']:.1e}", f"{s['nn_weight_norm']:.3f}",
                     str(s["nn_frozen"]).lower()])
    print()


def literal_seeds():
    print("### The literal preset over ten seeds of the initial weights\n")
    header(["case", "without NN [mm]", "with NN, median [mm]", "with NN, min..max [mm]",
            "seeds where the NN helps"])
    for case in (1, 2):
        off = sim(f"paper-case{case}", nn=False)["position_error_rms_m"]
        on = sorted(sim(f"paper-case{case}", f"[controller.nn]\nseed = {seed}\n")["position_error_rms_m"]
                    for seed in range(1, 11))
        helps = sum(1 for x in on if x < off)
        median = (on[4] + on[5]) / 2
        row([str(case), f"{off * 1e3:.3f}", f"{median * 1e3:.3f}",
             f"{on[0] * 1e3:.3f}..{on[-1] * 1e3:.3f}", f"{helps} of 10"])
    print()


def per_sample_gamma():
    print("### Gamma applied per sample instead of per second (literal preset)\n")
    header(["case", "gamma", "e_p rms [mm]", "force rms [N]"])
    for case in (1, 2):
        for g in ("0.04", "40.0"):
            s = sim(f"paper-case{case}", f"[controller.nn]\ngamma1 = {g}\ngamma2 = {g}\n")
            row([str(case), f"{g}/s" + (" (0.04 per sample)" if g == "40.0" else " (0.04 per second)"),
                 mm(s), newton(s)])
    print()


CHOICES = [
    ("K_F = 100/s", "[controller]\nk_f = 100.0\n", "[controller]\nk_f = 0.0\n"),
    ("projected output", "[controller.nn]\nproject_output = true\n", "[controller.nn]\nproject_output = false\n"),
    ("zero output layer", "[controller.nn]\ninit = \"zero-output\"\n", "[controller.nn]\ninit = \"uniform\"\n"),
    ("Gamma = 1/s", "[controller.nn]\ngamma1 = 1.0\ngamma2 = 1.0\n", "[controller.nn]\ngamma1 = 0.04\ngamma2 = 0.04\n"),
]


def ablation():
    print("### Ablation: each tuned choice alone, and each one removed\n")
    header(["case", "change", "e_p rms with NN [mm]", "e_p rms without NN [mm]", "NN gain",
            "force rms with NN [N]"])
    for case in (1, 2):
        for label, preset, overlay in (
            [("paper preset as printed", f"paper-case{case}", "")]
            + [(f"paper + {name} only", f"paper-case{case}", add) for name, add, _ in CHOICES]
            + [("tuned preset", f"tuned-case{case}", "")]
            + [(f"tuned without {name}", f"tuned-case{case}", remove) for name, _, remove in CHOICES]
        ):
            on = sim(preset, overlay)
            off = sim(preset, overlay, nn=False)
            row([str(case), label, mm(on), mm(off), ratio(off, on), newton(on)])
    print()


def gamma_sweep():
    print("### Learning gain sweep (tuned preset, Gamma1 = Gamma2)\n")
    header(["gamma [1/s]", "case 1 e_p rms [mm]", "case 1 force rms [N]", "case 2 e_p rms [mm]",
            "case 2 force rms [N]"])
    for g in (0.1, 0.25, 0.5, 1.0, 2.0, 5.0, 10.0):
        cells = [f"{g}"]
        for case in (1, 2):
            s = sim(f"tuned-case{case}", f"[controller.nn]\ngamma1 = {g}\ngamma2 = {g}\n")
            cells += [mm(s), newton(s)]
        row(cells)
    print()


def k_d_versus_nn():
    print("### The NN against a larger K_D (tuned preset)\n")
    header(["K_D", "case 1 without NN [mm]", "case 1 with NN [mm]", "case 2 without NN [mm]",
            "case 2 with NN [mm]"])
    for k_d in (1, 2, 5, 10, 20, 50, 100):
        cells = [f"{k_d}"]
        for case in (1, 2):
            overlay = f"[controller]\nk_d = {k_d}.0\n"
            cells += [mm(sim(f"tuned-case{case}", overlay, nn=False)), mm(sim(f"tuned-case{case}", overlay))]
        row(cells)
    print()


def open_choices():
    print("### Choices the paper leaves open (tuned preset, NN on)\n")
    header(["variant", "case 1 e_p rms [mm]", "case 1 force rms [N]", "case 2 e_p rms [mm]",
            "case 2 force rms [N]"])
    for label, overlay in (
        ("as shipped: sigmoid, delay line, elbow up", ""),
        ("tanh activation", "[controller.nn]\nactivation = \"tanh\"\n"),
        ("input [r_p, r_pr', r_pr'']", "[controller.nn]\ninput = \"reference-state\"\n"),
        ("elbow down", "[robot]\nelbow = \"down\"\n"),
        ("12 hidden units", "[controller.nn]\nhidden = 12\n"),
    ):
        cells = [label]
        for case in (1, 2):
            s = sim(f"tuned-case{case}", overlay)
            cells += [mm(s), newton(s)]
        row(cells)
    print()


def printed_coriolis():
    print("### The plant with the printed Coriolis coefficient 0.476\n")
    header(["preset", "NN", "e_p rms [mm] (0.467)", "e_p rms [mm] (0.476)"])
    for case in (1, 2):
        for nn in (True, False):
            a = sim(f"tuned-case{case}", nn=nn)
            b = sim(f"tuned-case{case}", "[plant.dynamics]\ncoriolis = 0.476\n", nn=nn)
            row([f"tuned-case{case}", "on" if nn else "off", mm(a), mm(b)])
    print()


if __name__ == "__main__":
    if not os.path.exists(NNCOMP):
        sys.exit("build first: cargo build --release")
    eight_runs()
    literal_seeds()
    per_sample_gamma()
    ablation()
    gamma_sweep()
    k_d_versus_nn()
    open_choices()
    printed_coriolis()
