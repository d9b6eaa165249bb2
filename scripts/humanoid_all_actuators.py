#!/usr/bin/python3
"""plants/humanoid.json with every one of its 21 hinges' references an action, for the fits of
docs/scale.md ("A humanoid-sized log"): the balancing LQR is the same, the actions are its 21
joint references (the plant file's six arm actions and 15 more alike: abdomen, hips, knees,
ankles), explored within +-RANGE rad. The robot falls often under such a walk; each fall starts a
new episode, which is what a log of this size needs, not a controller.

Usage: /usr/bin/python3 scripts/humanoid_all_actuators.py --out humanoid_all.json [--range 0.1]
"""
import argparse
import json
import os

PLANTS = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "plants")


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", required=True, help="plant file to write")
    parser.add_argument("--range", type=float, default=0.1, help="explored range, rad")
    args = parser.parse_args()
    with open(os.path.join(PLANTS, "humanoid.json")) as f:
        plant = json.load(f)
    model = plant["model"]
    if not os.path.isabs(model):
        plant["model"] = os.path.normpath(os.path.join(PLANTS, model))
    hinges = [s["name"] for s in plant["states"]
              if s["type"] == "joint_position" and not s["name"].startswith("root_")]
    template = plant["actions"][0]
    plant["actions"] = [dict(template, name=f"{h}_ref", setpoints=[{"state": h}]) for h in hinges]
    walk = plant["exploration"]["actions"][0]
    plant["exploration"]["actions"] = [dict(walk, action=f"{h}_ref", range=[-args.range, args.range])
                                       for h in hinges]
    plant["description"] = (f"plants/humanoid.json with its {len(hinges)} hinges' references as "
                            "actions (scripts/humanoid_all_actuators.py)")
    with open(args.out, "w") as f:
        json.dump(plant, f, indent=1)
    print(f"wrote {args.out}: {len(plant['states'])} states, {len(hinges)} actions")


if __name__ == "__main__":
    main()
