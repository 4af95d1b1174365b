#!/usr/bin/env python3
"""Writes flow-head.json: a head pulled and pushed into shape by surface flow (seed 004's
force-based editing, the `flow` tool of docs/scripted-sessions.md).

The right hand closes on the front of a sphere and pulls a nose out of it (the surface follows a
spring spread by a finite-support Gaussian, and the hand feels the spring), then pushes two eye
sockets in, and the last push is undone and redone through the session's history.
The targets are corrected by running the script (refine_targets.py):
  python3 examples/scripts/make-flow-scripts.py --refine build/bin/sculptbench
"""
import argparse
import json
import math
import os

from refine_targets import refine

CENTRE = (0.0, 0.05, 0.0)
RADIUS = 0.08


def on_sphere(direction):
    n = math.sqrt(sum(d * d for d in direction))
    return [CENTRE[i] + RADIUS * direction[i] / n for i in range(3)], [d / n for d in direction]


class Session:
    def __init__(self):
        self.t = 0.0
        self.keys = {"left": [{"t_s": 0.0, "position_m": [-0.25, 0.0, 0.2], "posture": "relaxed"}],
                     "right": [{"t_s": 0.0, "position_m": [0.2, 0.05, 0.25], "posture": "open"}]}

    def right(self, dt, position=None, posture=None):
        self.t += dt
        k = {"t_s": round(self.t, 4)}
        if position is not None:
            k["position_m"] = [round(v, 5) for v in position]
        else:
            k["position_m"] = self.keys["right"][-1]["position_m"]
        k["posture"] = posture or self.keys["right"][-1]["posture"]
        self.keys["right"].append(k)


def grab(s, direction, depth_m, hold_s=1.2):
    """Close the hand on the surface at direction and pull it out by depth_m (push: < 0)."""
    p, n = on_sphere(direction)
    out = [p[i] + 0.05 * n[i] for i in range(3)]
    s.right(0.6, out, "open")
    s.right(0.4, p)
    s.right(0.1, posture="fist")
    s.right(0.3)
    s.right(1.2, [p[i] + depth_m * n[i] for i in range(3)])
    s.right(hold_s)  # the surface catches up with the hand
    s.right(0.1, posture="open")
    s.right(0.3)
    s.right(0.4, out)


def head():
    s = Session()
    s.right(0.3)
    grab(s, (0.0, 0.0, 1.0), 0.04)          # the nose
    grab(s, (-0.4, 0.45, 1.0), -0.012)      # the left eye socket
    grab(s, (0.4, 0.45, 1.0), -0.012)       # the right eye socket
    last = s.t
    s.right(0.5, [0.2, 0.05, 0.25])
    s.right(0.5)
    return {
        "format": "sculptbench-script",
        "version": 2,
        "name": "pull a nose and push eye sockets into a head",
        "seed": 17,
        "duration_s": round(s.t + 0.5, 1),
        "flow": {"model": {"sphere": {"centre_m": list(CENTRE), "radius_m": RADIUS, "subdivisions": 4}},
                 "hand": "right", "radius_m": 0.035, "stiffness_n_per_m": 100, "mobility": 0.5,
                 "geometry_rate_hz": 60},
        "hands": s.keys,
        "head": [{"t_s": 0.0, "position_m": [0.25, 0.2, 0.45]}],
        "events": [{"t_s": 0.05, "name": "haptics.arm", "params": {"hand": "both"}},
                   {"t_s": round(last + 0.2, 2), "name": "session.undo"},
                   {"t_s": round(last + 0.4, 2), "name": "session.redo"}],
        "frames": [{"t_s": round(s.t + 0.2, 1), "name": "head", "output": "anaglyph"}],
    }


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--refine", metavar="SCULPTBENCH")
    parser.add_argument("--iterations", type=int, default=4)
    args = parser.parse_args()
    sc = head()
    if args.refine:
        sc = refine(sc, args.refine, args.iterations)
    path = os.path.join(os.path.dirname(os.path.abspath(__file__)), "flow-head.json")
    with open(path, "w") as f:
        json.dump(sc, f, indent=1)
        f.write("\n")
    print("wrote", path, "duration", sc["duration_s"], "s")


if __name__ == "__main__":
    main()
