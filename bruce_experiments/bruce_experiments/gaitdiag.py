"""Per-step diagnostics of the walk against the model the planner assumes (issue 16), in-process only (they
need the WBC's contact forces). No rclpy.

The planner (paper IV) takes the CoP at the centre of the stance sole and the LIPM about it with
omega = sqrt(g / c_z); each step it predicts, by (5b), the DCM at the step's end. Per step this records:

  dcm_error        the DCM measured at touchdown minus the LIPM's prediction from the step's first tick to
                   the touchdown (as (5b) predicts, at the actual step duration), in
                   the step's heading frame (sagittal, lateral) [m]: what the model misses in one step (the
                   summary gives lateral values towards the stance foot's outer side: they alternate)
  cop_offset       the CoP of the WBC's stance contact forces minus the stance foothold, heading frame, mean
                   and standard deviation over the step [m]; the LIPM turns a mean offset d into a DCM error
                   of about -d (e^(omega T) - 1) per step
  landing_error    where the swing foot landed (the new stance sole) minus the last planned foothold [m]
  com_height       the CoM above the stance sole against the c_z = g / omega^2 the planner used [m]
  t_star           the adapted duration at the step's end and whether T* sat at t_min or t_max
  touchdown_early  T* at the step's end minus the step's actual duration [s]: a contact before the planned end
                   (the swing foot meeting a ground higher than its reference expects) ends the step with the
                   DCM short of where (5b) put it for T*: the plan's next offset starts too large
  step             the new stance sole minus the old one, heading frame [m] (the gait's length and width)

and over all walking ticks ``t_star_at_bound_fraction``: the share of ticks with T* at a bound.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from bruce_common.lipm import DragLipm
from bruce_description.model import GRAVITY

BOUND_TOL_S = 1e-3  # T* this close to t_min or t_max counts as at the bound
MIN_STANCE_FORCE_N = 1.0  # below this the stance foot carries no weight: no CoP


@dataclass
class _Step:
    start: float
    stance: int
    foot: np.ndarray
    heading: float
    t_first: float = math.nan  # the step's first tick and its DCM
    xi_first: np.ndarray | None = None
    omega: float = math.nan
    target: np.ndarray | None = None  # the latest planned foothold of the swing foot
    cop: list = field(default_factory=list)
    com_h: list = field(default_factory=list)
    c_z: float = math.nan
    t_star: float = math.nan


class GaitDiagnostics:
    def __init__(self, t_min: float, t_max: float, contact_ids, data, lipm: DragLipm | None = None):
        self.t_min, self.t_max = t_min, t_max
        self.lipm = lipm or DragLipm((0.0, 0.0))  # the planner's model (lipm_drag): its DCM and c_z
        self.contact_ids = contact_ids  # WBC frame ids, CONTACTS order: l toe, l heel, r toe, r heel
        self.data = data  # the WBC's Pinocchio data (its frames are those of the last tick)
        self.steps: list[dict] = []
        self.walking_ticks = 0
        self.bound_ticks = 0
        self._cur: _Step | None = None

    def _frame(self, heading: float, v) -> list:
        c, s = math.cos(heading), math.sin(heading)
        return [c * v[0] + s * v[1], -s * v[0] + c * v[1]]

    def tick(self, t: float, plan, state, forces: np.ndarray) -> None:
        """One walking control tick: ``plan`` the plan the tick followed, ``state`` the estimate, ``forces`` the
        WBC's contact forces (4, 3)."""
        if plan is None:
            return
        cur = self._cur
        if cur is None or abs(plan.phase_start - cur.start) > 1e-9:
            if cur is not None:
                self._close(cur, plan, t, self._dcm(state))
            cur = self._cur = _Step(plan.phase_start, plan.stance, np.asarray(plan.stance_foot, float).copy(),
                                    float(state.heading))
        self.walking_ticks += 1
        if min(abs(plan.duration - self.t_min), abs(plan.duration - self.t_max)) < BOUND_TOL_S:
            self.bound_ticks += 1
        p0 = cur.foot[:2]
        xi = self._dcm(state)
        if cur.xi_first is None:
            cur.t_first, cur.xi_first, cur.omega = t, xi, float(plan.omega)
            cur.c_z = GRAVITY / self.lipm.omega(float(plan.omega)) ** 2
        cur.target = np.asarray(plan.footholds[0][:2], dtype=float).copy()
        cur.t_star = float(plan.duration)
        j0 = 0 if plan.stance == 0 else 2
        fz = forces[j0:j0 + 2, 2]
        total = float(fz[0] + fz[1])
        if total > MIN_STANCE_FORCE_N:
            pts = [self.data.oMf[self.contact_ids[j]].translation for j in (j0, j0 + 1)]
            cop = (fz[0] * pts[0][:2] + fz[1] * pts[1][:2]) / total
            cur.cop.append(self._frame(cur.heading, cop - p0))
        cur.com_h.append(float(state.com_pos[2] - cur.foot[2]))

    def _dcm(self, state) -> np.ndarray:
        if not self.lipm.on:
            return np.asarray(state.dcm[:2], dtype=float)
        return self.lipm.dcm(state.com_pos, state.dcm, float(state.omega), float(state.heading))

    def _close(self, st: _Step, next_plan, t: float, xi: np.ndarray) -> None:
        """The step ended (the plan switched stance at this tick, time ``t``, DCM ``xi``)."""
        p0 = st.foot[:2]
        pred = p0 + (st.xi_first - p0) * math.exp(st.omega * (t - st.t_first))
        cop = np.array(st.cop) if st.cop else np.full((1, 2), math.nan)
        landed = np.asarray(next_plan.stance_foot[:2], dtype=float)
        self.steps.append({
            "t": round(float(next_plan.phase_start), 4), "stance": "left" if st.stance == 0 else "right",
            "dcm_error": self._frame(st.heading, xi - pred),
            "cop_offset_mean": np.nanmean(cop, axis=0).tolist(), "cop_offset_std": np.nanstd(cop, axis=0).tolist(),
            "landing_error": self._frame(st.heading, landed - st.target),
            "com_height": float(np.mean(st.com_h)), "c_z": float(st.c_z), "t_star": st.t_star,
            "t_star_at_bound": min(abs(st.t_star - self.t_min), abs(st.t_star - self.t_max)) < BOUND_TOL_S,
            "touchdown_early": st.t_star - (t - st.start), "step": self._frame(st.heading, landed - p0),
        })

    def summary(self, skip: int = 3) -> dict:
        """Means over the steps after the first ``skip`` (the start of the walk), and the T* bound share."""
        steps = self.steps[skip:]
        out = {"t_star_at_bound_fraction": self.bound_ticks / self.walking_ticks if self.walking_ticks else None,
               "steps_analysed": len(steps)}
        if not steps:
            return out

        def mean(key, i=None):
            v = np.array([s[key] if i is None else s[key][i] for s in steps], dtype=float)
            return float(np.nanmean(v)), float(np.nanstd(v))

        # lateral values alternate with the stance side: reported towards the stance foot's outer side (+ = to
        # the left in left stance, to the right in right stance); the landed foot is the other one
        side = np.array([1.0 if s["stance"] == "left" else -1.0 for s in steps])
        for key, label, sign in (("dcm_error", "dcm_error_m", side), ("cop_offset_mean", "cop_offset_m", side),
                                 ("landing_error", "landing_error_m", -side)):
            v = np.array([s[key] for s in steps], dtype=float)
            sag, lat = v[:, 0], v[:, 1] * sign
            out[f"{label}_sagittal_mean"], out[f"{label}_sagittal_sd"] = _r(np.nanmean(sag)), _r(np.nanstd(sag))
            out[f"{label}_lateral_outward_mean"], out[f"{label}_lateral_outward_sd"] = (_r(np.nanmean(lat)),
                                                                                      _r(np.nanstd(lat)))
        out["touchdown_early_s_mean"], out["touchdown_early_s_sd"] = (_r(x) for x in mean("touchdown_early"))
        out["step_length_m_mean"] = _r(mean("step", 0)[0])
        out["step_width_m_mean"] = _r(np.mean([abs(s["step"][1]) for s in steps]))
        out["com_height_m_mean"] = round(mean("com_height")[0], 4)
        out["c_z_m_mean"] = round(mean("c_z")[0], 4)
        return out


def _r(x) -> float:
    return round(float(x), 5)


def plot(steps: list[dict], path, title: str = "") -> None:
    """Per step: the DCM error of (5b), the WBC's CoP offset from the foothold and the landing error
    (sagittal and lateral), and T* against the step's actual duration."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.array([s["t"] for s in steps])
    fig, axes = plt.subplots(4, 1, figsize=(10, 9), sharex=True)
    for ax, key, name in ((axes[0], "dcm_error", "DCM at touchdown - (5b) [cm]"),
                          (axes[1], "cop_offset_mean", "WBC CoP - foothold [cm]"),
                          (axes[2], "landing_error", "landed - planned foothold [cm]")):
        v = np.array([s[key] for s in steps]) * 100.0
        ax.plot(t, v[:, 0], "k.-", lw=0.8, label="sagittal")
        ax.plot(t, v[:, 1], "c.-", lw=0.8, label="lateral")
        ax.axhline(0.0, color="gray", lw=0.6)
        ax.set_ylabel(name, fontsize=8)
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    axes[3].plot(t, [s["t_star"] for s in steps], "k.-", lw=0.8, label="T* at the step's end")
    axes[3].plot(t, [s["t_star"] - s["touchdown_early"] for s in steps], "m.", ms=4, label="the step's duration")
    axes[3].legend(loc="upper right", fontsize=8)
    axes[3].set_ylabel("T* [s]")
    axes[3].set_xlabel("touchdown time [s]")
    axes[3].grid(alpha=0.3)
    fig.suptitle(title or "gait against the LIPM the planner assumes")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
