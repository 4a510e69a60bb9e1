"""Gymnasium's MuJoCo Reacher driven by the paper's spiking controller on the
emulated chip, through `chipemu serve` and the Python link client.

    chipemu serve --board reacher &
    python python/examples/gym_reacher.py --board reacher [--episodes 3]

Every environment step (20 ms) the loop turns the joint errors and
velocities into PPC biases (the host's encoding and gains from the shipped
controllers), sends one bias frame that runs 20 chip steps of 1 ms, and
turns the returned E/F spike counts into torques: each spike is the
calibrated torque impulse of `host run --arm reacher`, spread over the
environment step. The target is reached through the arm's inverse
kinematics.
"""

import argparse
import math
import tempfile
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import chipemu

STEPS_PER_FRAME = 20  # chip steps of 1 ms per 20 ms environment step
CALIBRATION_STEP_S = 0.01  # the calibrated torque acts over one 10 ms plant step
LINKS = (0.1, 0.11)  # Reacher's link lengths, m


def ik(x, y, q):
    """The joint angles of the 2-link arm reaching (x, y) nearest to q
    (elbow up or down; the shoulder wrapped to the nearest turn)."""
    l1, l2 = LINKS
    c = np.clip((x * x + y * y - l1 * l1 - l2 * l2) / (2 * l1 * l2), -1, 1)
    best = None
    for q2 in (math.acos(c), -math.acos(c)):
        q1 = math.atan2(y, x) - math.atan2(l2 * math.sin(q2), l1 + l2 * math.cos(q2))
        q1 += 2 * math.pi * round((q[0] - q1) / (2 * math.pi))
        cand = np.array([q1, q2])
        if best is None or np.abs(cand - q).sum() < np.abs(best - q).sum():
            best = cand
    return best


def bias(value, scale, max_bias):
    """A bias in voltage units as (mantissa, exponent), as the host encodes it."""
    b = min(max(value, 0.0), max_bias) * scale
    exp = 0
    while abs(b) / 2**exp > 4095 and exp < 7:
        exp += 1
    return int(round(b / 2**exp)), exp


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--board", default="reacher")
    p.add_argument("--episodes", type=int, default=3)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--seconds", type=int, default=6, help="per episode (the chip's E/F rates cap the speed)")
    a = p.parse_args()

    image = chipemu.shipped("reacher")
    scale = image.report()["scale"]
    enc = chipemu.controllers()["reacher"]["snn"]["encoding"]
    per_spike = chipemu.reacher_torque_per_spike()  # N·m over one 10 ms plant step
    env = gym.make("Reacher-v5")
    gear = env.unwrapped.model.actuator_gear[:, 0]
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "reacher.img"
        image.save(str(path))
        link = chipemu.IpcLink(a.board, str(path))
        ports = link.bias_ports
        probes = link.spike_probes
        frames = []
        for ep in range(a.episodes):
            obs, _ = env.reset(seed=a.seed + ep)
            link.reset()
            data = env.unwrapped.data
            goal = ik(*env.unwrapped.get_body_com("target")[:2], data.qpos[:2])
            dist = []
            for _ in range(a.seconds * 50):
                q, qd = data.qpos[:2], data.qvel[:2]
                mant, exp = {}, {}
                for j, name in enumerate(("shoulder", "elbow")):
                    e = q[j] - goal[j]
                    for port, value in ((f"{name}.eppc_pos", enc["error_gain"] * e),
                                        (f"{name}.eppc_neg", -enc["error_gain"] * e),
                                        (f"{name}.dppc_pos", enc["velocity_gain"] * qd[j]),
                                        (f"{name}.dppc_neg", -enc["velocity_gain"] * qd[j])):
                        mant[port], exp[port] = bias(value, scale, enc["max_bias"])
                t = time.perf_counter()
                counts = link.exchange([mant[n] for n in ports], exp=[exp[n] for n in ports], steps=STEPS_PER_FRAME)
                frames.append(time.perf_counter() - t)
                spikes = dict(zip(probes, counts))
                torque = np.array([(int(spikes[f"{n}.e"]) - int(spikes[f"{n}.f"])) * per_spike[j]
                                   for j, n in enumerate(("shoulder", "elbow"))]) * CALIBRATION_STEP_S / env.unwrapped.dt
                obs, _, _, _, _ = env.step(np.clip(torque / gear, -1, 1))
                dist.append(float(np.linalg.norm(obs[8:10])))
            print(f"episode {ep}: distance to target {100 * dist[0]:.1f} cm → {100 * dist[-1]:.2f} cm after {a.seconds} s")
        del link
    print(f"frame round trip (20 chip steps) median {1e6 * np.median(frames):.0f} µs")


if __name__ == "__main__":
    main()
