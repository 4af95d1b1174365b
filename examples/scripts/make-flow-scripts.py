#!/usr/bin/env python3
"""Writes the surface-flow example scripts (the `flow` tool of docs/scripted-sessions.md).

flow-head.json: a head pulled and pushed into shape by surface flow (seed 004's force-based
editing). The right hand closes on the front of a sphere and pulls a nose out of it (the surface
follows a spring spread by a finite-support Gaussian, and the hand feels the spring), then pushes
two eye sockets in, and the last push is undone and redone through the session's history.
flow-head-eyes.json: the same head, then two eyes drilled right through it (a cylinder placed at
the hand; the fronts meet and merge: genus 2).
flow-cup.json: a cup: a sphere blended with a cylinder, hollowed by a drilled cylinder, given a
handle by a torus blend (genus 1).
flow-starfish.json: a starfish grown from a sphere by five embossing strokes drawn in the air.
flow-bunny-bank.json: a round bank body with an embossed "S" drawn on its surface (the hand
presses: the blobs follow the pressure) and a coin slot drilled with a box.
The strokes follow the tracked hand, so those two need --refine.
The targets are corrected by running the scripts (refine_targets.py):
  build/bin/sculptbench calibrate --procedure all --out /tmp/calibration.json --comfort-points 4
  python3 examples/scripts/make-flow-scripts.py --refine build/bin/sculptbench \
      --calibration /tmp/calibration.json
"""
import argparse
import json
import math
import os

from refine_targets import calibrations, refine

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


def add(a, b, k=1.0):
    return [a[i] + k * b[i] for i in range(3)]


def unit(v):
    n = math.sqrt(sum(x * x for x in v))
    return [x / n for x in v]


def tool(s, events, params):
    """Switches the flow tool now (a flow.tool event)."""
    events.append({"t_s": round(s.t + 0.05, 3), "name": "flow.tool", "params": params})
    s.right(0.2)


def stroke(s, points, dt=0.08, approach=None):
    """Draws a stroke: the open hand goes to the first point, closes, follows the points, opens."""
    first = points[0]
    s.right(0.6, approach or first, "open")
    s.right(0.3, first)
    s.right(0.2, posture="fist")
    s.right(0.25)
    for p in points[1:]:
        s.right(dt, p)
    s.right(0.15)
    s.right(0.1, posture="open")
    s.right(0.3)


def place(s, position, hold_s=0.6, wait_s=1.0):
    """Closes the hand at position (a blend or drill primitive is placed there), then opens."""
    s.right(0.6, position, "open")
    s.right(0.3)
    s.right(0.1, posture="fist")
    s.right(hold_s)
    s.right(0.1, posture="open")
    s.right(wait_s)


def script(name, duration, flow, s, events, frame, head=(0.25, 0.2, 0.45)):
    return {
        "format": "sculptbench-script",
        "version": 2,
        "name": name,
        "seed": 17,
        "duration_s": round(duration, 1),
        "flow": flow,
        "hands": s.keys,
        "head": [{"t_s": 0.0, "position_m": list(head)}],
        "events": [{"t_s": 0.05, "name": "haptics.arm", "params": {"hand": "both"}}] + events,
        "frames": [{"t_s": round(duration - 0.3, 1), "name": frame, "output": "anaglyph"}],
    }


def head_eyes():
    """The head of head(), then both eyes drilled right through it along z (genus 2)."""
    # The head's hand targets as refined in flow-head.json (the drills need no refinement: their
    # cylinders are placed at centre_m when the hand closes).
    with open(os.path.join(os.path.dirname(os.path.abspath(__file__)), "flow-head.json")) as f:
        sc = json.load(f)
    s = Session()
    s.keys = sc["hands"]
    s.t = s.keys["right"][-1]["t_s"]
    events = [e for e in sc["events"] if e["name"] != "haptics.arm"]
    for x in (-1.0, 1.0):
        p, n = on_sphere((0.4 * x, 0.45, 1.0))
        tool(s, events, {"tool": "drill", "primitive": "cylinder", "radius_m": 0.011,
                         "half_length_m": 0.12, "axis": [0, 0, 1],
                         "centre_m": [round(p[0], 5), round(p[1], 5), 0.0], "speed_m_per_s": 0.04})
        place(s, [p[0], p[1], p[2] + 0.03], wait_s=2.5)
    s.right(0.5, [0.2, 0.05, 0.25])
    s.right(0.5)
    return script("pull a nose, push eye sockets and drill the eyes through a head", s.t + 0.8,
                  sc["flow"], s, events, "head_eyes")


def starfish():
    """Five arms grown out of a sphere by embossing strokes drawn in the air."""
    centre, r = [0.0, 0.05, 0.0], 0.04
    s = Session()
    events = []
    s.right(0.3)
    tool(s, events, {"tool": "emboss", "blob_radius_m": 0.011, "speed_m_per_s": 0.03})
    for k in range(5):
        a = math.radians(90.0 + 72.0 * k)
        d = [math.cos(a), 0.0, math.sin(a)]
        start = add(centre, d, r - 0.004)
        end = add(centre, d, r + 0.045)
        pts = [add(start, d, 0.049 * i / 8.0) for i in range(9)]
        stroke(s, pts, dt=0.12, approach=add(add(centre, d, r + 0.02), [0, 1, 0], 0.04))
        s.right(1.5)
    s.right(0.5, [0.2, 0.05, 0.25])
    s.right(0.5)
    flow = {"model": {"sphere": {"centre_m": centre, "radius_m": r, "subdivisions": 4}},
            "hand": "right", "geometry_rate_hz": 60}
    # Seen from above, as it lies.
    return script("a starfish grown from a sphere by five strokes in the air", s.t + 0.8, flow,
                  s, events, "starfish", head=(0.0, 0.42, 0.32))


def bunny_bank():
    """A bank: an "S" embossed on the front (drawn pressing on the surface), a coin slot on top."""
    centre, r = [0.0, 0.05, 0.0], 0.08
    s = Session()
    events = []
    s.right(0.3)
    tool(s, events, {"tool": "emboss", "blob_radius_m": 0.0055, "pressure_gain_per_n": 0.5,
                     "speed_m_per_s": 0.02, "contact_stiffness_n_per_m": 300})
    a = 0.011  # the S's arc radius
    uv = []
    for i in range(13):  # the upper arc: right, over the top, down the left, to the middle
        th = math.radians(0.0 + 270.0 * i / 12.0)
        uv.append((a * math.cos(th), a + a * math.sin(th)))
    for i in range(1, 13):  # the lower arc: the middle, right, bottom, left
        ph = math.radians(90.0 - 270.0 * i / 12.0)
        uv.append((a * math.cos(ph), -a + a * math.sin(ph)))
    front, ex, ey = [0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]
    pts = []
    for u, v in uv:
        d = unit([r * front[i] + u * ex[i] + v * ey[i] for i in range(3)])
        pts.append(add(centre, d, r - 0.004))  # pressing 4 mm into the surface
    stroke(s, pts, dt=0.1, approach=add(pts[0], front, 0.03))
    s.right(1.5)
    tool(s, events, {"tool": "drill", "primitive": "box", "half_extent_m": [0.022, 0.03, 0.0045],
                     "centre_m": [0.0, 0.135, 0.0], "merge": False, "speed_m_per_s": 0.03})
    place(s, [0.0, r + centre[1] + 0.01, -0.005], wait_s=2.0)
    s.right(0.5, [0.2, 0.05, 0.25])
    s.right(0.5)
    flow = {"model": {"sphere": {"centre_m": centre, "radius_m": r, "subdivisions": 5}},
            "hand": "right", "geometry_rate_hz": 60}
    return script("a bank with an embossed S and a drilled coin slot", s.t + 0.8, flow, s,
                  events, "bunny_bank")


def cup():
    """A cup: blend a cylinder over a sphere, drill its inside, blend a torus handle (genus 1)."""
    centre = [0.0, 0.05, 0.0]
    s = Session()
    events = []
    s.right(0.3)
    grip = [0.0, 0.16, 0.0]  # the hand closes above the cup to place each primitive
    tool(s, events, {"tool": "blend", "primitive": "cylinder", "radius_m": 0.05,
                     "half_length_m": 0.05, "axis": [0, 1, 0], "centre_m": centre, "merge": False,
                     "speed_m_per_s": 0.03})
    place(s, grip, wait_s=1.5)
    tool(s, events, {"tool": "drill", "primitive": "cylinder", "radius_m": 0.035,
                     "half_length_m": 0.075, "axis": [0, 1, 0],
                     "centre_m": [0.0, 0.09, 0.0], "merge": False,
                     "speed_m_per_s": 0.04})
    place(s, grip, wait_s=2.0)
    side = [0.12, 0.05, 0.0]
    tool(s, events, {"tool": "blend", "primitive": "torus", "radius_m": 0.025,
                     "minor_radius_m": 0.0065, "axis": [0, 0, 1],
                     "centre_m": [0.07, 0.05, 0.0], "speed_m_per_s": 0.03})
    place(s, side, wait_s=2.5)
    s.right(0.5, [0.2, 0.05, 0.25])
    s.right(0.5)
    flow = {"model": {"sphere": {"centre_m": centre, "radius_m": 0.045, "subdivisions": 4}},
            "hand": "right", "geometry_rate_hz": 60}
    return script("a cup: blended, drilled, given a torus handle", s.t + 0.8, flow, s, events,
                  "cup")


SCRIPTS = {"flow-head.json": head, "flow-head-eyes.json": head_eyes, "flow-cup.json": cup,
           "flow-starfish.json": starfish, "flow-bunny-bank.json": bunny_bank}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--refine", metavar="SCULPTBENCH")
    parser.add_argument("--iterations", type=int, default=4)
    parser.add_argument("--calibration", metavar="FILE",
                        help="refine for this calibration (the demo's) instead of --nominal")
    parser.add_argument("--only", action="append", choices=sorted(SCRIPTS),
                        help="write only this script (repeatable)")
    args = parser.parse_args()
    scripts = SCRIPTS
    # flow-head.json first: flow-head-eyes.json starts from its refined targets.
    for name in args.only or sorted(scripts, key=lambda n: (n != "flow-head.json", n)):
        sc = scripts[name]()
        if args.refine:
            sc = refine(sc, args.refine, args.iterations, calibrations(args))
        path = os.path.join(os.path.dirname(os.path.abspath(__file__)), name)
        with open(path, "w") as f:
            json.dump(sc, f, indent=1)
            f.write("\n")
        print("wrote", path, "duration", sc["duration_s"], "s")


if __name__ == "__main__":
    main()
