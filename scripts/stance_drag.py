#!/usr/bin/env python3
"""The drag of the stance joints' damping on the CoM, for the planner's LIPM (``lipm_drag``, bruce_common.lipm).

While walking, bruce_wbc damps the stance leg's joints around rest (``joint_kd``, with the torques). Over a foot at
rest the joint velocities that carry the base at v are dq = S v (bruce_wbc's LegIK.stance_velocity); the damping's
torque -kd dq then does the work of a force F = -kd S^T S v on the base. Per unit mass, along the heading (x) and
across it (y): beta = diag(kd S^T S) / m. Printed as JSON, with a one-line summary; the robot at its stand posture,
heading 0, either leg (they are mirror images).

    python scripts/stance_drag.py [--params-dir params]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def stance_drag(params_dir: Path = ROOT / "params") -> dict:
    import pinocchio as pin

    from bruce_common.params import load_node_params
    from bruce_wbc.config import NODE_NAME, WBC_PARAMS
    from bruce_wbc.controller import Controller

    p = load_node_params(NODE_NAME, WBC_PARAMS, params_dir / "wbc.yaml")
    controller = Controller(p)
    robot = controller.robot
    q = pin.neutral(robot.pin_model)
    q[7:] = robot.stand_joint_positions
    out = {"joint_kd": p.joint_kd, "mass_kg": robot.total_mass, "legs": {}}
    for side in ("l", "r"):
        S = np.stack([controller.ik.stance_velocity(q, side, e, 0.0) for e in np.eye(3)], axis=1)
        B = p.joint_kd * S.T @ S
        out["legs"][side] = {"B_diag_N_s_per_m": np.diag(B).round(4).tolist(),
                             "beta_per_s": (np.diag(B)[:2] / robot.total_mass).round(3).tolist()}
    out["lipm_drag"] = out["legs"]["l"]["beta_per_s"]
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--params-dir", type=Path, default=ROOT / "params")
    a = ap.parse_args(argv)
    r = stance_drag(a.params_dir)
    print(json.dumps(r, indent=1))
    print(f"stance drag: joint_kd {r['joint_kd']} N m s/rad -> lipm_drag {r['lipm_drag']} 1/s "
          f"(along, across the heading; params/common.yaml has the value the planner uses)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
