#!/usr/bin/env python3
"""Writes sketch-teddy.json: a teddy bear sketched with both hands, rigged and waving.

The script is what a person at the workbench would do, one gesture at a time (docs/sketching.md,
"How a sketch goes"): point and close the hand to create a ball and draw its radius, two fingers
on both hands and close them to create a metaline (arms and legs), select the body as the root,
bones from each joint to the next, then grab the timeline and the right paw to record a wave.
The virtual user holds its wrists at their targets (and carries its arms' weight), but the
tracker mounts and the guidance forces put the tracked hand a centimetre or three away from
where it was asked to be. A person corrects that by eye; this generator does it by running the
script on the simulated workstation with the demo's calibration and moving each target by how
far the tracked hand missed it, a few times over (refine_targets.py).

Run it again after changing the figure:
  build/bin/sculptbench calibrate --procedure all --out /tmp/calibration.json --comfort-points 4
  python3 examples/scripts/make-sketch-teddy.py --refine build/bin/sculptbench \
      --calibration /tmp/calibration.json
"""
import argparse
import json
import math
import os

from refine_targets import calibrations, refine

UNIT_M = 0.02  # metres per model unit
ORIGIN_M = (0.0, 0.02, 0.08)  # where the model's origin sits on the bench
SUPPORT = 2.0  # bounded kernel support radius, model units


def world(p):
    return [round(ORIGIN_M[i] + p[i] * UNIT_M, 5) for i in range(3)]


# The figure in model units: (centre, radius) balls and (a, b, radius) metalines.
BODY = ((0.0, 0.7, 0.0), 1.55)
BELLY = ((0.0, -0.9, 0.2), 1.7)
HEAD = ((0.0, 3.5, 0.0), 1.5)
EARS = [((-1.3, 4.8, -0.2), 0.6), ((1.3, 4.8, -0.2), 0.6)]
SNOUT = ((0.0, 3.0, 1.6), 0.75)
ARMS = [((-1.6, 1.3, 0.0), (-3.4, -0.4, 0.6), 0.56), ((1.6, 1.3, 0.0), (3.4, -0.4, 0.6), 0.56)]
LEGS = [((-0.9, -2.0, 0.0), (-1.2, -4.0, 0.7), 0.62), ((0.9, -2.0, 0.0), (1.2, -4.0, 0.7), 0.62)]

REST = {"left": (-0.2, 0.0, 0.2), "right": (0.2, 0.0, 0.2)}
TIMELINE = {"start_m": [-0.12, 0.17, 0.1], "end_m": [0.12, 0.17, 0.1], "duration_s": 2.0}


class Session:
    def __init__(self):
        self.t = 0.0
        self.keys = {"left": [], "right": []}
        self.pos = dict(REST)
        self.posture = {"left": "open", "right": "open"}
        for h in ("left", "right"):
            self.key(h)
            # Palm down, fingers toward the screen: reaching into the model from the front.
            self.keys[h][0]["orientation_wxyz"] = [0.70710678, -0.70710678, 0.0, 0.0]

    def key(self, hand, t=None):
        t = self.t if t is None else t
        k = {"t_s": round(t, 4), "position_m": list(self.pos[hand]), "posture": self.posture[hand]}
        keys = self.keys[hand]
        if keys and abs(keys[-1]["t_s"] - k["t_s"]) < 1e-9:
            if "orientation_wxyz" in keys[-1]:
                k["orientation_wxyz"] = keys[-1]["orientation_wxyz"]
            keys[-1] = k
        else:
            keys.append(k)

    def hold(self, dt, hands=("left", "right")):
        self.t += dt
        for h in hands:
            self.key(h)

    def move(self, hand, to, dt):
        """Moves a hand (posture unchanged) over dt seconds, the other one holding."""
        other = "left" if hand == "right" else "right"
        self.key(other)
        self.t += dt
        self.pos[hand] = tuple(to)
        self.key(hand)
        self.key(other)

    def pose(self, hand, posture, hold=0.3):
        """Changes a hand's posture in 0.1 s and holds it (longer than the 50 ms dwell)."""
        self.t += 0.1
        self.posture[hand] = posture
        self.key(hand)
        self.hold(hold, (hand,))

    def both(self, posture, hold=0.3):
        self.t += 0.1
        for h in ("left", "right"):
            self.posture[h] = posture
            self.key(h)
        self.hold(hold)


def approach(s, hand, p, dt=0.5):
    """Moves a hand to p from the front, so that it passes no other pick point on the way (the
    machine keeps a point it passed within 2 cm of until the hand is 3 cm away)."""
    s.move(hand, [p[0], p[1], p[2] + 0.06], 0.6 * dt)
    s.move(hand, p, 0.4 * dt)


def ball(s, centre, radius, away=(0.0, 0.0, 1.0)):
    p = world(centre)
    approach(s, "right", p)
    s.hold(0.1)
    s.pose("right", "point", 0.35)  # preview at the finger
    s.pose("right", "fist", 0.25)  # created at the finger
    n = math.sqrt(sum(a * a for a in away))
    out = [p[i] + away[i] / n * radius * UNIT_M for i in range(3)]
    s.move("right", out, 0.4)  # the radius follows the hand; the attractor pulls back
    s.hold(0.2)
    s.pose("right", "open", 0.2)  # kept


def metaline(s, a, b, radius, away=(0.0, 0.0, 1.0)):
    # The dominant (right) hand holds one end, the left the other.
    approach(s, "left", world(b) if b[0] < 0 else world(a))
    approach(s, "right", world(a) if b[0] < 0 else world(b))
    s.hold(0.1)
    s.pose("right", "two", 0.2)  # one hand: the other is guided to do the same
    s.pose("left", "two", 0.3)  # both: the segment is previewed between them
    s.both("fist", 0.25)  # created
    p = s.pos["right"]
    n = math.sqrt(sum(x * x for x in away))
    s.move("right", [p[i] + away[i] / n * radius * UNIT_M for i in range(3)], 0.4)
    s.hold(0.2)
    s.pose("right", "open", 0.1)  # kept
    s.pose("left", "open", 0.1)
    s.move("left", REST["left"], 0.4)


def select(s, point):
    approach(s, "right", world(point))
    s.hold(0.1)
    s.pose("right", "point", 0.3)  # near a pick point: highlighted
    s.pose("right", "fist", 0.25)  # selected


def root(s, point):
    select(s, point)
    s.pose("right", "open", 0.3)  # no root yet: the root is created there


def bone(s, parent, child):
    select(s, parent)
    s.pose("right", "open", 0.25)  # a root exists: waiting for the bone's other end
    approach(s, "right", world(child))
    s.pose("right", "point", 0.25)
    s.pose("right", "fist", 0.25)  # the bone from the joint to this point
    s.pose("right", "open", 0.25)


def scrub(s, time_s):
    f = time_s / TIMELINE["duration_s"]
    p = [TIMELINE["start_m"][i] + f * (TIMELINE["end_m"][i] - TIMELINE["start_m"][i]) for i in range(3)]
    s.move("right", p, 0.5)
    s.hold(0.1)
    s.pose("right", "fist", 0.3)  # grab the timeline: the time follows the finger
    s.pose("right", "open", 0.2)


def grab_move(s, at_model, to_model):
    approach(s, "right", world(at_model))
    s.hold(0.1)
    s.pose("right", "fist", 0.25)  # grab the joint's collision sphere
    s.move("right", world(to_model), 0.5)  # the extremity turns about its parent
    s.hold(0.2)
    s.pose("right", "open", 0.25)  # released: a key frame at the timeline's time


def rotate(centre, length, direction):
    n = math.sqrt(sum(a * a for a in direction))
    return tuple(centre[i] + direction[i] / n * length for i in range(3))


def main():
    s = Session()
    s.hold(0.3)
    ball(s, *BODY)
    ball(s, *BELLY)
    ball(s, *HEAD, away=(1.0, 0.0, 0.0))
    for c, r in EARS:
        ball(s, c, r, away=(0.0, 1.0, 0.0))
    ball(s, *SNOUT, away=(0.0, -1.0, 0.0))
    for a, b, r in ARMS + LEGS:
        metaline(s, a, b, r)
    # The skeleton: the body is the root; head, ears and snout hang from it; each limb is two
    # joints (the end at the body, then the paw or foot).
    root(s, BODY[0])
    bone(s, BODY[0], HEAD[0])
    for c, _ in EARS:
        bone(s, HEAD[0], c)
    bone(s, HEAD[0], SNOUT[0])
    for a, b, _ in ARMS + LEGS:
        bone(s, BODY[0], a)
        bone(s, a, b)
    # The wave: the right paw at rest at 0 s, raised at 0.6 s, lowered a little at 1.2 s, raised
    # again at 1.8 s (each key recorded when the paw is released).
    shoulder, paw, _ = ARMS[1]
    length = math.dist(shoulder, paw)
    raised = rotate(shoulder, length, (0.55, 0.8, 0.25))
    lowered = rotate(shoulder, length, (0.9, 0.3, 0.3))
    grab_move(s, paw, paw)
    scrub(s, 0.6)
    grab_move(s, paw, raised)
    scrub(s, 1.2)
    grab_move(s, raised, lowered)
    scrub(s, 1.8)
    grab_move(s, lowered, raised)
    s.move("right", REST["right"], 0.5)
    s.hold(0.3)
    duration = math.ceil(s.t + 0.5)
    sketched = round(s.t, 2)
    script = {
        "format": "sculptbench-script",
        "version": 2,
        "name": "sketch a teddy bear and make it wave",
        "seed": 5,
        "duration_s": duration,
        "sketch": {"unit_m": UNIT_M, "iso_level": 1.0, "kernel": "bounded",
                   "support_radius": SUPPORT, "resolution": 64, "timeline": TIMELINE},
        "hands": s.keys,
        "head": [{"t_s": 0.0, "position_m": [0.0, 0.3, 0.55]}],
        "events": [{"t_s": 0.05, "name": "haptics.arm", "params": {"hand": "both"}}],
        "frames": [
            {"t_s": 4.0, "name": "sketching_body"},
            {"t_s": 17.0, "name": "sketching_limbs"},
            {"t_s": sketched, "name": "sketched", "output": "anaglyph"},
        ] + [
            {"t_s": sketched + 0.1 * (i + 1), "timeline_s": t, "name": "wave_%02d" % i}
            for i, t in enumerate([0.0, 0.3, 0.6, 0.9, 1.2, 1.5, 1.8])
        ],
    }
    return script


def cli():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--refine", metavar="SCULPTBENCH",
                        help="correct the targets by running the script with this executable")
    parser.add_argument("--iterations", type=int, default=4)
    parser.add_argument("--calibration", metavar="FILE",
                        help="refine for this calibration (the demo's) instead of --nominal")
    args = parser.parse_args()
    script = main()
    if args.refine:
        script = refine(script, args.refine, args.iterations, calibrations(args))
    path = os.path.join(os.path.dirname(os.path.abspath(__file__)), "sketch-teddy.json")
    with open(path, "w") as f:
        json.dump(script, f, indent=1)
        f.write("\n")
    print("wrote", path, "duration", script["duration_s"], "s")


if __name__ == "__main__":
    cli()
