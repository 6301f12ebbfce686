"""In-process lockstep runner: the same cores and the same ticks as the nodes (sim, estimator, planner,
controller), no DDS.

One control tick per sim control period (``control_rate_hz``): sensors -> estimator -> controller tick
(bruce_wbc.controller.Controller: modes, references, QP, swing IK, the command, on the latest plan) -> sim;
then the planner tick (bruce_planner.tick.PlannerTick, at ``replan_rate_hz`` of the robot's time) whose plan
the next tick follows. The planner
and the controller are the objects the planner and WBC nodes run; only the messages are missing.
Deterministic for a seed, independent of machine load; used by the scenario tests and for sweeps.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from bruce_common.lipm import DragLipm
from bruce_common.params import load_node_params
from bruce_common.qp import SOLVED
from bruce_description import model as desc
from bruce_wbc import modes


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
    wbc_us: list = field(default_factory=list)  # the controller tick: model update + QP + swing + IK + command
    swing_err: list = field(default_factory=list)  # |ankle reference - ankle| of the swing foot [m]
    planner_us: list = field(default_factory=list)  # planner tick (kinematics + QP update + solve + gait phase)
    est_us: list = field(default_factory=list)  # estimator update
    est_ori_err_deg: list = field(default_factory=list)  # estimate vs ground truth
    est_vel_err: list = field(default_factory=list)  # |base velocity error| [m/s]
    est_com_err: list = field(default_factory=list)  # |CoM position error| [m]
    cmd: list = field(default_factory=list)  # commanded (v_x, v_y, w_z)
    yaw: list = field(default_factory=list)  # true torso yaw [rad]
    push: list = field(default_factory=list)  # a push is acting (bool)
    touchdowns: list = field(default_factory=list)  # (time, duration of the step that ended)
    modes: list = field(default_factory=list)  # (time, controller mode) at every change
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
        from bruce_planner.tick import PlannerTick
        from bruce_sim.config import NODE_NAME as SIM
        from bruce_sim.config import SIM_PARAMS
        from bruce_sim.physics import SimPhysics
        from bruce_wbc.config import NODE_NAME as WBC
        from bruce_wbc.config import WBC_PARAMS
        from bruce_wbc.controller import Controller

        d = Path(params_dir) if params_dir else None
        path = (lambda n: d / f"{n}.yaml") if d else (lambda n: None)  # noqa: E731
        self.sim = SimPhysics(load_node_params(SIM, SIM_PARAMS, path("sim"), sim_overrides))
        self.est = ComplementaryEstimator(load_node_params(EST, ESTIMATOR_PARAMS, path("estimator"),
                                                           estimator_overrides))
        self.est.reset(base_pos=self.sim.ground_truth().base_pos)  # odometry frame = the start pose
        self.wp = load_node_params(WBC, WBC_PARAMS, path("wbc"), wbc_overrides)
        self.controller = Controller(self.wp)
        self.planner_tick = PlannerTick(load_node_params(PLAN, PLANNER_PARAMS, path("planner"), planner_overrides))
        self.ticks = 0
        self.cmd_vel = [0.0, 0.0, 0.0]
        self.pushes: list = []  # pending (t0, force (3,), duration), sorted by t0
        self.damping = False
        self.plan = None
        self.log = RunLog()
        self._sole_sites = [self.sim.model.site(desc.SOLE_FRAMES[s]).id for s in "lr"]
        self._base_body = self.sim.model.body(desc.BASE_BODY).id
        self._last_step_duration = self.planner.p.t_nom
        from .gaitdiag import GaitDiagnostics

        core = self.controller.core
        self.gait = GaitDiagnostics(self.planner.p.t_min, self.planner.p.t_max, core.contact_ids, core.data,
                                    DragLipm(self.planner.p.lipm_drag))

    # the objects the nodes own, under the names the tools use
    @property
    def planner(self):
        """The footstep planner core (gait phase, QP, command filter)."""
        return self.planner_tick.core

    @property
    def wbc(self):
        """The whole-body QP core (its model quantities are those of the last tick)."""
        return self.controller.core

    @property
    def stand_ref(self):
        return self.controller.stand_ref

    @property
    def walking(self) -> bool:
        return self.controller.mode == modes.WALKING

    # operator requests, as a teleop / scenario node sends them
    def schedule_push(self, t0: float, force, duration: float) -> None:
        """A world-frame force on the torso from sim time t0 for ``duration`` s."""
        self.pushes.append((float(t0), np.asarray(force, dtype=float), float(duration)))
        self.pushes.sort(key=lambda p: p[0])

    def damp(self) -> None:
        """DAMPING from now on (the controller's DAMPING request; the estimator keeps running)."""
        self.damping = True
        self.controller.request(modes.DAMPING)

    def stop_walking(self) -> None:
        """Back to standing at the next touchdown (a STANDING request while walking)."""
        self.controller.request(modes.STANDING)

    def set_command(self, vx: float, vy: float, wz: float) -> None:
        """The velocity command, re-sent every planner tick as a /cmd_vel publisher would."""
        self.cmd_vel = [vx, vy, wz]

    def start_walking(self) -> None:
        self.controller.request(modes.WALKING)

    # the tick -----------------------------------------------------------------
    def tick(self) -> None:
        from bruce_estimator.core import EstimatorSample

        sim, ctrl, pt = self.sim, self.controller, self.planner_tick
        while self.pushes and self.pushes[0][0] <= sim.time + 1e-9:
            _t0, force, duration = self.pushes.pop(0)
            sim.apply_push(force, duration)
        s = sim.sensors()
        t_est = time.perf_counter()
        e = self.est.update(EstimatorSample(s.time, s.q, s.dq, s.gyro, s.accel, s.contacts))
        self.log.est_us.append((time.perf_counter() - t_est) * 1e6)
        t = e.time = s.time
        mode_before = ctrl.mode
        out = ctrl.tick(e)  # the command, on the latest plan
        if out.mode_changed or not self.log.modes:
            self.log.modes.append((t, out.mode))
        if mode_before in (modes.STANDING, modes.WALKING) and e.valid:
            self.log.wbc_us.append(out.tick_us)
            self.log.qp_status.append(out.qp_status)
        if out.swing_err is not None:
            self.log.swing_err.append(out.swing_err)
        if mode_before == modes.WALKING and out.mode == modes.WALKING and e.valid and out.qp_status == SOLVED:
            self.gait.tick(t, ctrl.plan, e, ctrl.last_forces)
        if pt.due(t):  # the replan the next tick follows (as bruce-control runs them)
            t_plan = time.perf_counter()
            pt.core.cmd.set(self.cmd_vel, t)
            duration = pt.core.duration if pt.core.walking else math.nan
            plan = pt.tick(e, walking=e.valid and ctrl.mode == modes.WALKING)
            if plan is not None:
                self.log.planner_us.append((time.perf_counter() - t_plan) * 1e6)
                ctrl.set_plan(plan, t)
                self.plan = plan
                if plan.touchdown:
                    self.log.touchdowns.append((t, duration))
        sim.set_command(out.command)
        sim.step()
        self.ticks += 1
        if e.valid:
            self._record(e)

    def _record(self, e) -> None:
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
        walking = self.planner.walking
        lg.step_duration.append(self.planner.duration if walking else math.nan)
        lg.stance.append(self.planner.stance if walking else -1)
        if not self.damping and (lg.tilt[-1] > 45.0 or g.base_pos[2] < 0.2):  # damped: sitting down is fine
            lg.fell = True

    def run_until(self, t_end: float) -> RunLog:
        while self.sim.time < t_end and not self.log.fell:
            self.tick()
        return self.log
