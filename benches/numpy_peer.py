#!/usr/bin/env python3
"""A plain NumPy version of the tuned-case1 closed loop, as a researcher's
first version would be: written from the paper's equations and the preset
file, one Python-level iteration per sample. It times itself and
`nncomp sim --preset tuned-case1` (the whole command, median of several
runs) and prints both and their ratio.

    cargo build --release && python3 -m pip install numpy && python3 benches/numpy_peer.py

Model (the paper's Section 5 with the preset's values): true inertia of
eq. (43), Coriolis of eq. (44) with the coefficient 0.467 that the
preset uses, g = 0 (45), kinematics (46)-(48), the rigid wall x = 0.55; the
nominal model of eqs. (49)-(51); the law (24)-(28) with r2 = lambda_d -
K_F e_f; the network (32) with the updates (38)-(41), three delay-line taps,
six sigmoid units, output layer starting at zero, output projected onto the
motion subspace. The plant: the contact force from J q'' + J' q' = 0, RK4
with the preset's substeps per 1 ms sample, projection onto the wall after
each step.
"""
import json
import os
import statistics
import subprocess
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
NNCOMP = os.path.join(ROOT, "target", "release", "nncomp")

T = 0.001
DURATION = 12.0
SUBSTEPS = 2
L1, L2, WALL = 0.4, 0.61, 0.55
TRUE = (1.747, 1.439, 0.467, 0.467)      # m11, m22, m12, Coriolis coefficient
NOMINAL = (1.0, 0.5, 0.2, 0.2)           # eqs. (49)-(50)
LAMBDA1, LAMBDA2, K_D, K_F = 30.0, 1.0, 1.0, 100.0
FORCE = 10.0
OFFSET, AMPLITUDE, FREQUENCY = 0.35, 0.25, 0.25
TAPS, HIDDEN, GAMMA = 3, 6, 1.0
# NUMPY_PEER_NN=0 runs both loops without the NN: then they compute the
# same deterministic loop, and their errors agree closely (a check that the
# peer is the same closed loop; with the NN the initial weights differ).
WITH_NN = os.environ.get("NUMPY_PEER_NN", "1") != "0"


def inertia(q, m):
    c = -m[2] * np.cos(q[1] - q[0])
    return np.array([[m[0], c], [c, m[1]]])


def coriolis(q, dq, m):
    s = m[3] * np.sin(q[1] - q[0])
    return np.array([[0.0, s * dq[1]], [-s * dq[0], 0.0]])


def position(q):
    return np.array([L1 * np.cos(q[0]) - L2 * np.cos(q[1]), L1 * np.sin(q[0]) - L2 * np.sin(q[1])])


def jac_j(q):
    return np.array([[-L1 * np.sin(q[0]), L2 * np.sin(q[1])]])


def jac_p(q):
    return np.array([[L1 * np.cos(q[0]), -L2 * np.cos(q[1])]])


def jac_j_dot(q, dq):
    return np.array([[-L1 * np.cos(q[0]) * dq[0], L2 * np.cos(q[1]) * dq[1]]])


def jac_p_dot(q, dq):
    return np.array([[-L1 * np.sin(q[0]) * dq[0], L2 * np.sin(q[1]) * dq[1]]])


def constrained(q, dq, u):
    """Acceleration and contact force on the rigid wall."""
    m_inv = np.linalg.inv(inertia(q, TRUE))
    j = jac_j(q)
    free = u - coriolis(q, dq, TRUE) @ dq
    schur = j @ m_inv @ j.T
    lam = -np.linalg.solve(schur, j @ m_inv @ free + jac_j_dot(q, dq) @ dq)
    return m_inv @ (free + j.T @ lam), lam


def project(q, dq):
    for _ in range(6):
        phi = position(q)[0] - WALL
        if abs(phi) < 1e-15:
            break
        j = jac_j(q)
        q = q - (j.T @ np.linalg.solve(j @ j.T, [phi])).ravel()
    j = jac_j(q)
    m_inv = np.linalg.inv(inertia(q, TRUE))
    dq = dq - m_inv @ j.T @ np.linalg.solve(j @ m_inv @ j.T, j @ dq)
    return q, dq


def plant_step(q, dq, u):
    h = T / SUBSTEPS
    for _ in range(SUBSTEPS):
        a1, _ = constrained(q, dq, u)
        a2, _ = constrained(q + 0.5 * h * dq, dq + 0.5 * h * a1, u)
        a3, _ = constrained(q + 0.5 * h * (dq + 0.5 * h * a1), dq + 0.5 * h * a2, u)
        a4, _ = constrained(q + h * (dq + 0.5 * h * a2), dq + h * a3, u)
        k2 = dq + 0.5 * h * a1
        k3 = dq + 0.5 * h * a2
        k4 = dq + h * a3
        q = q + h / 6.0 * (dq + 2 * k2 + 2 * k3 + k4)
        dq = dq + h / 6.0 * (a1 + 2 * a2 + 2 * a3 + a4)
        q, dq = project(q, dq)
    _, lam = constrained(q, dq, u)
    return q, dq, lam


def start():
    """At rest on the wall at y = OFFSET, elbow up (Newton from a guess)."""
    q = np.array([1.7, 3.0])
    for _ in range(50):
        err = position(q) - np.array([WALL, OFFSET])
        jq = np.vstack([jac_j(q), jac_p(q)])
        q = q - np.linalg.solve(jq, err)
    return q


def run():
    rng = np.random.default_rng(1)
    w1 = rng.uniform(-0.5, 0.5, (HIDDEN, TAPS))
    b1 = rng.uniform(-0.5, 0.5, HIDDEN)
    w2 = np.zeros((2, HIDDEN))
    b2 = np.zeros(2)
    q, dq, lam = start(), np.zeros(2), np.zeros(1)
    e_f = 0.0
    r_pr = None
    history = []
    e2t = np.array([[0.0], [1.0]])
    sq, n = 0.0, 0
    steps = int(round(DURATION / T))
    for k in range(steps):
        t = k * T
        w = 2 * np.pi * FREQUENCY
        r_pd = OFFSET - AMPLITUDE * np.sin(w * t)
        dr_pd = -AMPLITUDE * w * np.cos(w * t)
        ddr_pd = AMPLITUDE * w * w * np.sin(w * t)
        j, p = jac_j(q), jac_p(q)
        jq = np.vstack([j, p])
        q_map = np.linalg.inv(jq)
        q_dot = -q_map @ np.vstack([jac_j_dot(q, dq), jac_p_dot(q, dq)]) @ q_map
        r_p = position(q)[1]
        dr_p = (p @ dq)[0]
        e_p = r_p - r_pd
        force_error = lam[0] - FORCE
        e_f += T * force_error
        dr_pr = dr_pd - LAMBDA1 * e_p - LAMBDA2 * e_f
        ddr_pr = ddr_pd - LAMBDA1 * (dr_p - dr_pd) - LAMBDA2 * force_error
        s = dr_p - dr_pr
        r_pr = r_p if r_pr is None else r_pr + T * dr_pr
        if not history:
            history = [r_p] * TAPS
        history = history[1:] + [r_pr]
        m_hat = inertia(q, NOMINAL)
        c1 = m_hat @ q_dot + coriolis(q, dq, NOMINAL) @ q_map
        r2 = FORCE - K_F * e_f
        u = (m_hat @ q_map @ e2t).ravel() * ddr_pr + (c1 @ e2t).ravel() * dr_pr \
            - j.ravel() * r2 - (q_map @ e2t).ravel() * s * K_D
        x = np.array(history)
        theta = w1 @ x + b1
        f = 1.0 / (1.0 + np.exp(-theta))
        v = w2 @ f + b2
        projector = np.eye(2) - j.T @ (np.array([[1.0, 0.0]]) @ q_map.T)
        v = projector @ v
        e = (q_map @ e2t).ravel() * s
        delta = f * (1 - f) * (w2.T @ e)
        w1 -= T * GAMMA * np.outer(delta, x)
        b1 -= T * GAMMA * delta
        w2 -= T * GAMMA * np.outer(e, f)
        b2 -= T * GAMMA * e
        if WITH_NN:
            u = u + v
        if t >= 6.0 - 1e-9:
            sq += e_p * e_p
            n += 1
        q, dq, lam = plant_step(q, dq, u)
    return (sq / n) ** 0.5


def main():
    t0 = time.perf_counter()
    rms = run()
    peer_s = time.perf_counter() - t0
    times = []
    summary = None
    for _ in range(11):
        t1 = time.perf_counter()
        args = [NNCOMP, "sim", "--preset", "tuned-case1", "--from", "6", "--json"]
        if not WITH_NN:
            args.append("--no-nn")
        done = subprocess.run(args, capture_output=True, text=True, check=True)
        times.append(time.perf_counter() - t1)
        summary = json.loads(done.stdout)
    ours = statistics.median(times)
    print(f"numpy_peer (NN {'on' if WITH_NN else 'off'}): NumPy loop {peer_s:.2f} s (position error RMS [6, 12] s {rms * 1e3:.3f} mm); "
          f"nncomp sim --preset tuned-case1 {ours * 1e3:.1f} ms (median of 11, whole command; "
          f"{summary['position_error_rms_m'] * 1e3:.3f} mm); ratio {peer_s / ours:.0f}x")


if __name__ == "__main__":
    sys.exit(main())
