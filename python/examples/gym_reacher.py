"""Gymnasium's MuJoCo Reacher driven by the paper's spiking controller on the
emulated chip, through `chipemu serve` and the Python link client.

    chipemu serve --board reacher &
    python python/examples/gym_reacher.py --board reacher [--episodes 3]

Every environment step (20 ms) the loop turns the joint errors and
velocities into PPC biases (`chipemu.joint_biases`: the host's encoding,
with the shipped gains and error deadband), sends one bias frame that runs 20 chip steps
of 1 ms, and turns the returned motor spikes into torques as `host run --arm
reacher` does: each spike is a twitch, a calibrated torque profile that
moves its joint one angle step and stops it there. The error the network
sees counts the twitches still under way (an efference copy) and is scaled
by the controllers' GO signal, which rises from 0 at the start of each
episode. The target is reached through the arm's inverse kinematics.

Gymnasium holds each action for two 10 ms MuJoCo steps, so each twitch's
torques are averaged in pairs; the arm ends within a few mm of where the
host's plant would put it.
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
JOINTS = ("shoulder", "elbow")
# The motor units of each joint (compiler/netlists/reacher_joint.toml): each
# spike moves the joint one angle step up (extensor) or down (flexor).
EXTENSOR = ("e", "e_fine")
FLEXOR = ("f", "f_fine")
# Each joint's bias ports, in the order chipemu.joint_biases encodes them.
PPC_PORTS = ("eppc_pos", "eppc_neg", "dppc_pos", "dppc_neg")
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


def per_env_step(twitch, plant_steps):
    """A twitch's torques, held `plant_steps` MuJoCo steps each (their mean),
    and the fraction of the step still to move at the end of each."""
    torque, remaining = twitch["torque_nm"], twitch["remaining"]
    n = -(-max(len(torque), len(remaining)) // plant_steps)
    pad = lambda a: np.vstack([a, np.zeros((n * plant_steps - len(a), 2))])
    held = pad(torque).reshape(n, plant_steps, 2).mean(axis=1)
    left = pad(remaining)[plant_steps - 1 :: plant_steps]
    return held, left


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--board", default="reacher")
    p.add_argument("--episodes", type=int, default=3)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--seconds", type=int, default=4, help="per episode")
    a = p.parse_args()

    image = chipemu.shipped("reacher")
    scale = image.report()["scale"]
    go_rise_ms = chipemu.go_rise_ms("snn-chip", "reacher")
    twitch = chipemu.reacher_twitch()  # the chip network's angle step and twitch
    env = gym.make("Reacher-v5")
    gear = env.unwrapped.model.actuator_gear[:, 0]
    plant_steps = round(env.unwrapped.dt / twitch["dt_s"])
    held, left = per_env_step(twitch, plant_steps)
    step = twitch["angle_step_rad"]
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
            # Per coming environment step: the torque of the twitches under
            # way, and the angle they still have to move after it.
            torque_due = np.zeros((len(held), 2))
            angle_due = np.zeros((len(left) + 1, 2))
            dist = []
            for k in range(a.seconds * 50):
                q, qd = data.qpos[:2] + angle_due[0], data.qvel[:2]
                go = chipemu.go_gain(k * env.unwrapped.dt, go_rise_ms)
                mant, exp = {}, {}
                for j, name in enumerate(JOINTS):
                    biases = chipemu.joint_biases(go * (q[j] - goal[j]), qd[j], scale)
                    for port, (m, x) in zip(PPC_PORTS, biases):
                        mant[f"{name}.{port}"], exp[f"{name}.{port}"] = m, x
                t = time.perf_counter()
                counts = link.exchange([mant[n] for n in ports], exp=[exp[n] for n in ports], steps=STEPS_PER_FRAME)
                frames.append(time.perf_counter() - t)
                spikes = dict(zip(probes, counts))
                net = np.array([sum(int(spikes[f"{n}.{u}"]) for u in EXTENSOR)
                                - sum(int(spikes[f"{n}.{u}"]) for u in FLEXOR) for n in JOINTS])
                torque_due += net * held
                angle_due[1:] += net * step * left
                obs, _, _, _, _ = env.step(np.clip(torque_due[0] / gear, -1, 1))
                torque_due = np.vstack([torque_due[1:], np.zeros((1, 2))])
                angle_due = np.vstack([angle_due[1:], np.zeros((1, 2))])
                dist.append(float(np.linalg.norm(obs[8:10])))
            print(f"episode {ep}: distance to target {100 * dist[0]:.1f} cm → {100 * dist[-1]:.2f} cm after {a.seconds} s")
        del link
    print(f"frame round trip (20 chip steps) median {1e6 * np.median(frames):.0f} µs")


if __name__ == "__main__":
    main()
