"""Corrects a script's hand targets the way a person corrects by eye.

The simulated workstation's virtual user holds each wrist at its target (a spring, and it
carries its arm's weight as a person does, with gravity compensation or without), but the
tracker sits a few centimetres from the wrist and the tool's forces move the hand, so the
tracked hand is a few centimetres from where the script asked. refine() runs the script with
`sculptbench script` and moves every hand keyframe's target by how far the tracked wrist missed
it, a few times over. It runs the script once per calibration given (a calibration file from
`sculptbench calibrate`, or None for `--nominal`: the nominal tracker frames, no gravity
compensation) and moves each target by the mean of the misses. The example scripts are refined
with the demo's calibration (`sculptbench calibrate --procedure all --comfort-points 4`), as a
person calibrates first: with --nominal the trackers' nominal frames put each hand a centimetre
or three from where the calibrated frames put it (the mounts that calibration finds), and no
one set of targets can be right for both.
"""
import copy
import csv
import json
import math
import os
import subprocess
import tempfile


def measured_positions(out_dir):
    """hand -> (times_ns, positions) from hands.csv."""
    rows = {"left": ([], []), "right": ([], [])}
    with open(os.path.join(out_dir, "hands.csv")) as f:
        for r in csv.DictReader(f):
            t, p = rows[r["hand"]]
            t.append(int(r["t_ns"]))
            p.append((float(r["x_m"]), float(r["y_m"]), float(r["z_m"])))
    return rows


def calibrations(args):
    """The runs a generator's --calibration asks for: with that calibration (else --nominal)."""
    return (args.calibration,) if args.calibration else (None,)


def refine(script, sculptbench, iterations, calibrations=(None,)):
    """Moves every hand keyframe's target by where the tracked hand missed it (mean over the
    runs with each of `calibrations`: a calibration file, or None for --nominal)."""
    intended = copy.deepcopy(script["hands"])
    for it in range(iterations):
        runs = []
        for calibration in calibrations:
            with tempfile.TemporaryDirectory() as tmp:
                path = os.path.join(tmp, "script.json")
                with open(path, "w") as f:
                    json.dump(script, f)
                mode = ["--calibration", calibration] if calibration else ["--nominal"]
                subprocess.run([sculptbench, "script", path, "--out", tmp] + mode, check=True,
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
                runs.append(measured_positions(tmp))
        worst = 0.0
        for hand, keys in intended.items():
            for i, k in enumerate(keys):
                # Where the hand settles on this target: just before the next keyframe when the
                # hand holds still until then, else at the keyframe itself.
                held = i + 1 < len(keys) and keys[i + 1]["position_m"] == k["position_m"]
                miss = [0.0, 0.0, 0.0]
                for measured in runs:
                    positions = measured[hand][1]
                    if i + 1 == len(keys):
                        j = len(positions) - 1  # the last target holds to the end of the session
                    else:
                        t_ns = round((keys[i + 1]["t_s"] if held else k["t_s"]) * 1e9) - 1_000_000
                        j = min(max(0, t_ns // 1_000_000), len(positions) - 1)
                    for a in range(3):
                        miss[a] += (k["position_m"][a] - positions[j][a]) / len(runs)
                worst = max(worst, math.sqrt(sum(m * m for m in miss)))
                target = script["hands"][hand][i]["position_m"]
                script["hands"][hand][i]["position_m"] = [round(target[a] + miss[a], 5)
                                                          for a in range(3)]
        print("refinement %d: largest miss %.1f mm" % (it + 1, worst * 1e3))
    return script


