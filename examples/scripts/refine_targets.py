"""Corrects a script's hand targets the way a person corrects by eye.

The simulated workstation's virtual user holds each wrist at its target with a spring (500 N/m),
so the arms' weight, the tracker mounts and the tool's forces put the tracked wrist a few
centimetres from where the script asked. refine() runs the script with `sculptbench script`
(nominal tracker frames, no calibration: how the example scripts are run) and moves every hand
keyframe's target by how far the tracked wrist missed it, a few times over.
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


def refine(script, sculptbench, iterations):
    """Moves every hand keyframe's target by where the tracked hand missed it."""
    intended = copy.deepcopy(script["hands"])
    for it in range(iterations):
        with tempfile.TemporaryDirectory() as tmp:
            path = os.path.join(tmp, "script.json")
            with open(path, "w") as f:
                json.dump(script, f)
            subprocess.run([sculptbench, "script", path, "--out", tmp], check=True,
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            measured = measured_positions(tmp)
        worst = 0.0
        for hand, keys in intended.items():
            times, positions = measured[hand]
            for i, k in enumerate(keys):
                # Where the hand settles on this target: just before the next keyframe when the
                # hand holds still until then, else at the keyframe itself.
                held = i + 1 < len(keys) and keys[i + 1]["position_m"] == k["position_m"]
                if i + 1 == len(keys):
                    j = len(positions) - 1  # the last target holds to the end of the session
                else:
                    t_ns = round((keys[i + 1]["t_s"] if held else k["t_s"]) * 1e9) - 1_000_000
                    j = min(max(0, t_ns // 1_000_000), len(positions) - 1)
                miss = [k["position_m"][a] - positions[j][a] for a in range(3)]
                worst = max(worst, math.sqrt(sum(m * m for m in miss)))
                target = script["hands"][hand][i]["position_m"]
                script["hands"][hand][i]["position_m"] = [round(target[a] + miss[a], 5)
                                                          for a in range(3)]
        print("refinement %d: largest miss %.1f mm" % (it + 1, worst * 1e3))
    return script


