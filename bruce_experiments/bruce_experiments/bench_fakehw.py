"""`bruce bench fakehw`: the hardware path in real time (issue 14.5). `bruce launch fake-hw` (the BEAR driver and
the sensing-board node on the MuJoCo fake robot behind a fake BEAR chain on ptys, bruce-control beside them) under
the scripted user of `bruce_experiments.drive`: STANDING for ``stand_s``, then WALKING on /cmd_vel at ``cmd`` for
``walk_s``. DIR/fakehw.json: whether it stood, walked and fell, the distance on /odom, the modes, dead nodes."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path


def run(out: Path, stand_s: float = 30.0, walk_s: float = 20.0, cmd=(0.2, 0.0, 0.0), params_dir=None) -> dict:
    from bruce_bringup.graph import GraphOptions, graph_specs
    from bruce_common.rosenv import apply_ros_env_defaults

    from .drive import drive

    apply_ros_env_defaults()
    out.mkdir(parents=True, exist_ok=True)
    specs = graph_specs(GraphOptions(profile="fake-hw", lockstep=False, params=params_dir))
    print(f"[bench fakehw] fake-hw graph in real time: stand {stand_s:.0f} s, walk {walk_s:.0f} s at {cmd} ...",
          flush=True)
    r = drive(specs, stand_s=stand_s, walk_s=walk_s, cmd=cmd, log_dir=out / "logs",
              wall_timeout_s=stand_s + walk_s + 120.0)
    res = {"stand_s": stand_s, "walk_s": walk_s, "cmd": list(cmd), **dataclasses.asdict(r), "failed": r.failed}
    (out / "fakehw.json").write_text(json.dumps(res, indent=2, default=str))
    print(f"bench fakehw: stood {r.reached_standing}, walked {r.walked_s:.1f} of {walk_s:.0f} s, "
          f"{r.distance_m:.2f} m forward, failed {r.failed}, dead nodes {r.dead_nodes} -> {out / 'fakehw.json'}")
    return res
