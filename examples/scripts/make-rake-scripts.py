#!/usr/bin/env python3
"""Writes the clay-scraping example scripts: rake-car-body.json, rake-c-pillar.json and
sand-finish.json.

Both hands hold a rake (blade between the wrists, `rake` in docs/scripted-sessions.md) and pull
it toward the user (+z) through a clay buck, pass after pass:
  - rake-car-body.json: a rounded car-body section. A shallow level pass along the middle, then
    deeper passes toward each side with the blade tilted more and more (one hand lower than the
    other), so that the section's shoulders come out rounded; then an undo and a redo of the
    last stroke through the session's history.
  - rake-c-pillar.json: a warped C-pillar-like surface. Passes whose tilt turns from level to
    steep along the pull, so that the blade's edge sweeps a twisted (ruled) surface.
  - sand-finish.json: a sanded finish. A sanding pad in the right hand is pressed onto the
    roughly shaped top of a buck and moved over it in a raster, row after row, twice.
The sander's targets are corrected by running the script (refine_targets.py; the rakes' are
used as designed, see main()):
  build/bin/sculptbench calibrate --procedure all --out /tmp/calibration.json --comfort-points 4
  python3 examples/scripts/make-rake-scripts.py --refine build/bin/sculptbench \
      --calibration /tmp/calibration.json
"""
import argparse
import json
import os

from refine_targets import calibrations, refine

GRIP_HALF_SPAN_M = 0.1
LIFT_Y_M = 0.04  # above the clay between passes
BEHIND_Z_M = -0.05  # start of a pass, behind the clay
FRONT_Z_M = 0.13  # end of a pass, in front of it


class Session:
    def __init__(self):
        self.t = 0.0
        self.keys = {"left": [], "right": []}
        self.pos = {"left": [-GRIP_HALF_SPAN_M, LIFT_Y_M, 0.2], "right": [GRIP_HALF_SPAN_M, LIFT_Y_M, 0.2]}
        self.key()
        for h in ("left", "right"):
            self.keys[h][0]["posture"] = "fist"  # holding the rake's handles

    def key(self):
        for h in ("left", "right"):
            k = {"t_s": round(self.t, 4), "position_m": [round(v, 5) for v in self.pos[h]]}
            keys = self.keys[h]
            if keys and abs(keys[-1]["t_s"] - k["t_s"]) < 1e-9:
                keys[-1].update(k)
            else:
                keys.append(k)

    def both(self, centre_x, y_left, y_right, z, dt):
        """Moves the grips to (centre -+ half span, y, z) over dt seconds."""
        self.t += dt
        self.pos["left"] = [centre_x - GRIP_HALF_SPAN_M, y_left, z]
        self.pos["right"] = [centre_x + GRIP_HALF_SPAN_M, y_right, z]
        self.key()

    def hold(self, dt):
        self.t += dt
        self.key()


def edge_heights(centre_x, y_at_centre, slope):
    """The grips' heights for an edge through (centre_x, y_at_centre) with dy/dx = slope."""
    return y_at_centre - slope * GRIP_HALF_SPAN_M, y_at_centre + slope * GRIP_HALF_SPAN_M


def stroke(s, centre_x, start, end, pull_s=1.6):
    """One pass: lift, go behind the clay, lower to the start edge, pull to the end edge, lift.
    start and end are (y_at_centre, slope) at the back and the front of the pass."""
    yl0, yr0 = edge_heights(centre_x, *start)
    yl1, yr1 = edge_heights(centre_x, *end)
    s.both(centre_x, LIFT_Y_M, LIFT_Y_M, BEHIND_Z_M, 0.6)
    s.both(centre_x, yl0, yr0, BEHIND_Z_M, 0.4)
    s.hold(0.2)
    s.both(centre_x, yl1, yr1, FRONT_Z_M, pull_s)
    s.hold(0.2)
    s.both(centre_x, LIFT_Y_M, LIFT_Y_M, FRONT_Z_M, 0.4)


def script(name, s, clay, blade, material, events, frames):
    duration = round(s.t + 1.0, 1)
    return {
        "format": "sculptbench-script",
        "version": 2,
        "name": name,
        "seed": 11,
        "duration_s": duration,
        "rake": {"clay": clay, "material": material, "blade": blade,
                 "grip_half_span_m": GRIP_HALF_SPAN_M, "geometry_rate_hz": 30,
                 "max_edge_m": 0.004},
        "hands": s.keys,
        "head": [{"t_s": 0.0, "position_m": [0.0, 0.3, 0.4]}],
        "events": [{"t_s": 0.05, "name": "haptics.arm", "params": {"hand": "both"}}] + events,
        "frames": frames,
    }


def car_body():
    s = Session()
    s.hold(0.3)
    stroke(s, 0.0, (-0.002, 0.0), (-0.002, 0.0))
    for side in (-1, 1):
        stroke(s, side * 0.045, (-0.004, -side * 0.1), (-0.004, -side * 0.1))
        stroke(s, side * 0.07, (-0.009, -side * 0.3), (-0.009, -side * 0.3))
        stroke(s, side * 0.085, (-0.018, -side * 0.5), (-0.018, -side * 0.5))
    last = s.t
    s.both(0.0, LIFT_Y_M, LIFT_Y_M, 0.2, 0.5)
    s.hold(0.4)
    events = [{"t_s": round(last + 0.2, 2), "name": "session.undo"},
              {"t_s": round(last + 0.5, 2), "name": "session.redo"}]
    frames = [{"t_s": 3.0, "name": "first_pass"},
              {"t_s": round(s.t + 0.5, 1), "name": "car_body_section", "output": "anaglyph"}]
    return script("scrape a rounded car-body section", s,
                  {"box": {"min_m": [-0.08, -0.05, -0.02], "max_m": [0.08, 0.0, 0.1], "cells": 40}},
                  {"profile": "straight", "width_m": 0.05, "height_m": 0.03, "rake_angle_deg": 12},
                  "soft_oil_clay", events, frames)


def c_pillar():
    s = Session()
    s.hold(0.3)
    # Level at the back, tilted down toward +x at the front: a twisted ruled surface.
    for x in (-0.03, 0.0, 0.03):
        stroke(s, x, (-0.004, 0.0), (-0.008, -0.35), pull_s=1.8)
    s.both(0.0, LIFT_Y_M, LIFT_Y_M, 0.2, 0.5)
    frames = [{"t_s": round(s.t + 0.5, 1), "name": "c_pillar", "output": "anaglyph"}]
    return script("scrape a warped C-pillar-like surface", s,
                  {"box": {"min_m": [-0.06, -0.06, -0.02], "max_m": [0.06, 0.0, 0.1], "cells": 40}},
                  {"profile": "straight", "width_m": 0.06, "height_m": 0.03, "rake_angle_deg": 10},
                  "soft_oil_clay", [], frames)


def sand_finish():
    s = Session()
    for h in ("left", "right"):
        s.keys[h][0]["posture"] = "relaxed"
    s.pos["left"] = [-0.25, 0.0, 0.2]
    s.key()
    s.hold(0.3)
    press_y = -0.003  # the pad's face 3 mm into the clay's top: about 6 N on the foam
    for sweep in range(2):
        for row, z in enumerate((0.0, 0.02, 0.04, 0.06, 0.08)):
            x0, x1 = (-0.05, 0.05) if (row + sweep) % 2 == 0 else (0.05, -0.05)
            s.t += 0.4
            s.pos["right"] = [x0, 0.02, z]
            s.key()
            s.t += 0.3
            s.pos["right"] = [x0, press_y, z]
            s.key()
            s.hold(0.2)
            s.t += 1.2
            s.pos["right"] = [x1, press_y, z]
            s.key()
            s.t += 0.3
            s.pos["right"] = [x1, 0.02, z]
            s.key()
    s.t += 0.5
    s.pos["right"] = [0.2, 0.04, 0.2]
    s.key()
    duration = round(s.t + 1.0, 1)
    return {
        "format": "sculptbench-script",
        "version": 2,
        "name": "sand a roughly shaped buck to a finish",
        "seed": 13,
        "duration_s": duration,
        "sander": {"clay": {"box": {"min_m": [-0.07, -0.04, -0.03], "max_m": [0.07, 0.0, 0.11],
                                    "cells": 48, "roughness_m": 0.0012}},
                   "hand": "right", "pad_radius_m": 0.025, "rate_per_n_m": 60,
                   "geometry_rate_hz": 60},
        "hands": s.keys,
        "head": [{"t_s": 0.0, "position_m": [0.0, 0.3, 0.4]}],
        "events": [{"t_s": 0.05, "name": "haptics.arm", "params": {"hand": "both"}}],
        "frames": [{"t_s": 0.2, "name": "rough", "output": "mono"},
                   {"t_s": round(s.t + 0.5, 1), "name": "sanded", "output": "mono"}],
    }


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--refine", metavar="SCULPTBENCH")
    parser.add_argument("--iterations", type=int, default=4)
    parser.add_argument("--calibration", metavar="FILE",
                        help="refine for this calibration (the demo's) instead of --nominal")
    parser.add_argument("--only", help="write only this script (a file name)")
    args = parser.parse_args()
    here = os.path.dirname(os.path.abspath(__file__))
    for name, make in (("rake-car-body.json", car_body), ("rake-c-pillar.json", c_pillar),
                       ("sand-finish.json", sand_finish)):
        if args.only and args.only != name:
            continue
        sc = make()
        # The rakes' targets are the passes as designed: the virtual user puts its trackers on
        # them, and refining would chase the clay's resistance (the blade held up by the clay
        # at a keyframe moves the target deeper, pass after pass: deeper, torn grooves).
        if args.refine and name == "sand-finish.json":
            sc = refine(sc, args.refine, args.iterations, calibrations(args))
        with open(os.path.join(here, name), "w") as f:
            json.dump(sc, f, indent=1)
            f.write("\n")
        print("wrote", name, "duration", sc["duration_s"], "s")


if __name__ == "__main__":
    main()
