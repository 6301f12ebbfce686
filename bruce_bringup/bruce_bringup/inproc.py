"""In-process lockstep runner: the same cores as the nodes (sim, estimator, planner, WBC), no DDS.

One control tick per sim control period (1 ms): sensors -> estimator -> planner
(every ``planner_decimation`` ticks, 500 Hz) -> WBC (+ swing-leg IK, eq. 15) ->
JointCommand fields -> sim. Deterministic for a seed, independent of machine
load; used by the scenario tests and for fast sweeps.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from bruce_description import model as desc
from bruce_description.joint_command import MODE_DAMPING, MODE_DIRECT_FORCE, ActuatorCommand
from bruce_description.params import load_node_params

PLANNER_DECIMATION = 2  # planner at 500 Hz with a 1 kHz control tick (the paper's rate)
IDLE_KP, IDLE_KD = 60.0, 1.0


@dataclass
class RunLog:
    t: list = field(default_factory=list)
    com: list = field(default_factory=list)
    dcm: list = field(default_factory=list)
    feet: list = field(default_factory=list)
    step_duration: list = field(default_factory=list)
    stance: list = field(default_factory=list)
    tilt: list = field(default_factory=list)
    base: list = field(default_factory=list)
    qp_status: list = field(default_factory=list)
    wbc_us: list = field(default_factory=list)  # set_state + QP + torques + swing IK
    swing_err: list = field(default_factory=list)  # |ankle reference - ankle| of the swing foot [m]
    planner_us: list = field(default_factory=list)  # planner tick (QP update + solve + gait phase)
    est_ori_err_deg: list = field(default_factory=list)  # estimate vs ground truth
    est_vel_err: list = field(default_factory=list)  # |base velocity error| [m/s]
    est_com_err: list = field(default_factory=list)  # |CoM position error| [m]
    cmd: list = field(default_factory=list)  # commanded (v_x, v_y, w_z)
    yaw: list = field(default_factory=list)  # true torso yaw [rad]
    push: list = field(default_factory=list)  # a push is acting (bool)
    touchdowns: list = field(default_factory=list)  # (time, duration of the step that ended)
    fell: bool = False


class InprocRunner:
    def __init__(self, params_dir: Path | None = None, sim_overrides: dict | None = None,
                 planner_overrides: dict | None = None, wbc_overrides: dict | None = None,
                 estimator_overrides: dict | None = None):
        from bruce_estimator.config import ESTIMATOR_PARAMS
        from bruce_estimator.config import NODE_NAME as EST
        from bruce_estimator.core import ComplementaryEstimator
        from bruce_planner.config import NODE_NAME as PLAN
        from bruce_planner.config import PLANNER_PARAMS
        from bruce_planner.core import FootstepPlanner
        from bruce_sim.config import NODE_NAME as SIM
        from bruce_sim.config import SIM_PARAMS
        from bruce_sim.physics import SimPhysics
        from bruce_wbc.config import NODE_NAME as WBC
        from bruce_wbc.config import WBC_PARAMS
        from bruce_wbc.core import WholeBodyController
        from bruce_wbc.ik import LegIK
        from bruce_wbc.walking import WalkingReference

        d = Path(params_dir) if params_dir else None
        path = (lambda n: d / f"{n}.yaml") if d else (lambda n: None)  # noqa: E731
        self.sim = SimPhysics(load_node_params(SIM, SIM_PARAMS, path("sim"), sim_overrides))
        self.est = ComplementaryEstimator(load_node_params(EST, ESTIMATOR_PARAMS, path("estimator"),
                                                           estimator_overrides))
        self.est.reset(base_pos=self.sim.ground_truth().base_pos)  # odometry frame = the start pose
        self.wp = load_node_params(WBC, WBC_PARAMS, path("wbc"), wbc_overrides)
        self.wbc = WholeBodyController(self.wp)
        self.planner = FootstepPlanner(load_node_params(PLAN, PLANNER_PARAMS, path("planner"), planner_overrides))
        robot = self.sim.robot
        self.sole = {0: robot.frame_id(desc.SOLE_FRAMES["l"]), 1: robot.frame_id(desc.SOLE_FRAMES["r"])}
        self.walking_ref = WalkingReference(self.wp, self.wbc.sole_to_ankle)
        self.ik = LegIK(self.wbc.model, self.wbc.ankle_ids, self.wbc.robot_foot_offset)
        self.idle = ActuatorCommand(MODE_DIRECT_FORCE, robot.stand_joint_positions, np.zeros(10), np.zeros(10),
                                    np.full(10, IDLE_KP), np.full(10, IDLE_KD))
        self.stand_ref = None
        self.walking = False
        self.plan = None
        self.ticks = 0
        self.cmd_vel = [0.0, 0.0, 0.0]
        self.pushes: list = []  # pending (t0, force (3,), duration), sorted by t0
        self.stop_requested = False
        self.walk_requested = False
        self.damping = False
        self.log = RunLog()
        self._sole_sites = [self.sim.model.site(desc.SOLE_FRAMES[s]).id for s in "lr"]
        self._base_body = self.sim.model.body(desc.BASE_BODY).id

    def schedule_push(self, t0: float, force, duration: float) -> None:
        """A world-frame force on the torso from sim time t0 for ``duration`` s."""
        self.pushes.append((float(t0), np.asarray(force, dtype=float), float(duration)))
        self.pushes.sort(key=lambda p: p[0])

    def damp(self) -> None:
        """DAMPING from now on (the controllers stop; the estimator keeps running)."""
        self.damping = True

    def stop_walking(self) -> None:
        """Back to standing at the next touchdown (as the WBC's WALKING -> STANDING)."""
        self.stop_requested = True

    def set_command(self, vx: float, vy: float, wz: float) -> None:
        """The velocity command, re-sent every planner tick as a /cmd_vel publisher would."""
        self.cmd_vel = [vx, vy, wz]

    def start_walking(self) -> None:
        self.walk_requested = True

    def tick(self) -> None:
        from bruce_estimator.core import EstimatorSample
        from bruce_wbc.core import WbcReference

        sim, est, wbc, planner = self.sim, self.est, self.wbc, self.planner
        while self.pushes and self.pushes[0][0] <= sim.time + 1e-9:
            _t0, force, duration = self.pushes.pop(0)
            sim.apply_push(force, duration)
        s = sim.sensors()
        e = est.update(EstimatorSample(s.time, s.q, s.dq, s.gyro, s.accel, s.contacts))
        if not e.valid:
            sim.set_command(self.idle)
            sim.step()
            return
        if self.damping:
            sim.set_command(ActuatorCommand(MODE_DAMPING, stamp=sim.time))
            sim.step()
            self._record(e, None)
            return
        t_wbc = time.perf_counter()
        wbc.set_state(e.base_pos, e.base_rot, e.base_linvel, e.base_angvel, e.q, e.dq)
        t = sim.time
        if self.stand_ref is None:
            feet = np.mean([wbc.data.oMf[f].translation for f in wbc.contact_ids], axis=0)
            self.stand_ref = WbcReference(np.array([feet[0], feet[1], feet[2] + self.wp["stand_com_height"]]),
                                          np.zeros(3), np.eye(3), {"l": True, "r": True})
        ref = self.stand_ref
        if self.walk_requested:
            feet = {side: wbc.data.oMf[fid].translation.copy() for side, fid in self.sole.items()}
            heading = math.atan2(e.base_rot[1, 0], e.base_rot[0, 0])
            if not self.walking:
                stance = 0 if abs(e.dcm[1] - feet[0][1]) < abs(e.dcm[1] - feet[1][1]) else 1
                planner.start(t, stance, feet[stance], e.omega, heading)
                self.walking_ref.reset()
                self.walking = True
            if self.plan is None or self.ticks % PLANNER_DECIMATION == 0:
                t_plan = time.perf_counter()
                planner.cmd.set(self.cmd_vel, t)
                swing = 1 if planner.stance == 0 else 0
                contact = e.contact["r" if swing == 1 else "l"]
                duration = planner.duration
                self.plan = planner.tick(t, e.dcm, e.omega, heading, feet, contact)
                self.log.planner_us.append((time.perf_counter() - t_plan) * 1e6)
                if self.plan.touchdown:
                    self.log.touchdowns.append((t, duration))
                    if self.stop_requested:  # both feet down: stand from the next tick on
                        planner.stop()
                        self.walking = self.walk_requested = self.stop_requested = False
                        self.stand_ref = None
            ankles = {side: wbc.data.oMf[wbc.ankle_ids[side]].translation.copy() for side in "lr"}
            c, s_ = math.cos(heading), math.sin(heading)
            v_cmd = planner.cmd.active
            ref = self.walking_ref.reference(t, self.plan, ankles, heading,
                                             np.array([c * v_cmd[0] - s_ * v_cmd[1], s_ * v_cmd[0] + c * v_cmd[1]]),
                                             v_cmd[2], wbc.com)
        out = wbc.solve(ref)
        q_ref, dq_ref = e.q.copy(), np.zeros(10)
        kp, kd = np.full(10, self.wp["joint_kp"]), np.full(10, self.wp["joint_kd"])
        for side, (p_ref, v_ref, _a) in ref.swing_pos.items():  # IK compensation of the swing leg (15)
            q_leg, dq_leg = self.ik.solve(wbc.q, wbc.v, side, p_ref, v_ref, ref.swing_yaw.get(side, 0.0))
            leg = slice(0, 5) if side == "r" else slice(5, 10)
            q_ref[leg], dq_ref[leg] = q_leg, dq_leg
            kp[leg], kd[leg] = self.wp["swing_joint_kp"], self.wp["swing_joint_kd"]
            self.log.swing_err.append(float(np.linalg.norm(p_ref - wbc.data.oMf[wbc.ankle_ids[side]].translation)))
        self.log.wbc_us.append((time.perf_counter() - t_wbc) * 1e6)
        sim.set_command(ActuatorCommand(MODE_DIRECT_FORCE, q_ref, dq_ref, out.tau, kp, kd, stamp=t))
        sim.step()
        self.ticks += 1
        self._record(e, out)

    def _record(self, e, out) -> None:
        sim = self.sim
        g = sim.ground_truth()
        lg = self.log
        lg.t.append(sim.time)
        lg.com.append(g.com_pos.copy())
        lg.dcm.append(e.dcm.copy())
        lg.base.append(g.base_pos.copy())
        rot = sim.data.xmat[self._base_body].reshape(3, 3)
        c = (np.trace(e.base_rot.T @ rot) - 1.0) / 2.0
        lg.est_ori_err_deg.append(math.degrees(math.acos(max(-1.0, min(1.0, c)))))
        lg.est_vel_err.append(float(np.linalg.norm(e.base_linvel - g.base_linvel)))
        lg.est_com_err.append(float(np.linalg.norm(e.com_pos - g.com_pos)))
        lg.feet.append(np.array([sim.data.site_xpos[i][:2] for i in self._sole_sites]).ravel())
        lg.yaw.append(math.atan2(rot[1, 0], rot[0, 0]))
        lg.cmd.append(tuple(self.cmd_vel))
        lg.push.append(sim.push_active)
        lg.tilt.append(math.degrees(self.sim.torso_tilt()))
        lg.qp_status.append(out.status if out is not None else 1)
        lg.step_duration.append(self.planner.duration if self.walking else math.nan)
        lg.stance.append(self.planner.stance if self.walking else -1)
        if not self.damping and (lg.tilt[-1] > 45.0 or g.base_pos[2] < 0.2):  # damped: sitting down is fine
            lg.fell = True

    def run_until(self, t_end: float) -> RunLog:
        while self.sim.time < t_end and not self.log.fell:
            self.tick()
        return self.log
