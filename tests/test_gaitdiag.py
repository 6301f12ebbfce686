"""The gait diagnostics (issue 16) against the LIPM's closed form: a stance CoP (or, laterally on a line foot,
a CMP) offset d from the foothold makes the DCM miss the prediction by -d (e^(omega T) - 1) at the step's end;
the diagnostics must recover the sagittal d from the contact forces and both DCM errors, in the step's
heading frame."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from bruce_experiments.gaitdiag import GaitDiagnostics

OMEGA, T, DT = 5.2, 0.22, 0.002


def _walk(d_sag: float, d_lat: float, heading: float, steps: int = 6, early: float = 0.0):
    """Alternating steps on the exact LIPM about p0 + R(heading) (d_sag, d_lat), the toe and heel forces
    placing the CoP there (a line foot along the heading, toe/heel 4 cm either side of the sole centre); each
    step ends ``early`` before its planned T (a contact before the planned end)."""
    c, s = math.cos(heading), math.sin(heading)
    fwd, left = np.array([c, s]), np.array([-s, c])
    frames = [SimpleNamespace(translation=np.zeros(3)) for _ in range(4)]
    diag = GaitDiagnostics(0.18, 0.30, [0, 1, 2, 3], SimpleNamespace(oMf=frames))
    foot = np.zeros(2)
    xi = foot + 0.02 * fwd - 0.05 * left
    t = 0.0
    for k in range(steps):
        stance = k % 2  # 0 left, 1 right
        sign = 1.0 if stance == 0 else -1.0
        cop = foot + d_sag * fwd + sign * d_lat * left
        nxt = foot + 0.05 * fwd - sign * 0.14 * left
        j0 = 2 * stance
        frames[j0].translation = np.r_[foot + 0.04 * fwd, 0.0]
        frames[j0 + 1].translation = np.r_[foot - 0.04 * fwd, 0.0]
        a = float((cop - foot) @ fwd) / 0.08 + 0.5  # toe share of the normal force
        forces = np.zeros((4, 3))
        forces[j0, 2], forces[j0 + 1, 2] = 40.0 * a, 40.0 * (1.0 - a)
        plan = SimpleNamespace(phase_start=t, stance=stance, stance_foot=np.r_[foot, 0.0], omega=OMEGA,
                               duration=T, elapsed=0.0, footholds=np.array([np.r_[nxt, 0.0]]))
        t_act = T - early
        for i in range(int(round(t_act / DT))):
            plan.elapsed = i * DT
            state = SimpleNamespace(heading=heading, dcm=cop + (xi - cop) * math.exp(OMEGA * plan.elapsed),
                                    com_pos=np.array([0.0, 0.0, 9.81 / OMEGA ** 2]))
            diag.tick(t + plan.elapsed, plan, state, forces)
        xi = cop + (xi - cop) * math.exp(OMEGA * t_act)  # the DCM at touchdown, the next step's first tick
        t += t_act
        foot = nxt
    diag.tick(t, SimpleNamespace(phase_start=t, stance=steps % 2, stance_foot=np.r_[foot, 0.0], omega=OMEGA,
                                 duration=T, elapsed=0.0, footholds=np.array([np.r_[foot, 0.0]])),
              SimpleNamespace(heading=heading, dcm=xi, com_pos=np.zeros(3)), np.zeros((4, 3)))
    return diag


@pytest.mark.parametrize("heading", [0.0, 0.6])
def test_a_cop_offset_and_its_dcm_error_are_recovered(heading):
    d_sag, d_lat = -0.012, 0.004  # CoP 1.2 cm behind the foothold; the pivot 0.4 cm outward (angular momentum)
    diag = _walk(d_sag, d_lat, heading)
    out = diag.summary(skip=1)
    e = math.exp(OMEGA * T) - 1.0
    assert out["cop_offset_m_sagittal_mean"] == pytest.approx(d_sag, abs=1e-5)
    assert out["cop_offset_m_lateral_outward_mean"] == pytest.approx(0.0, abs=1e-9)  # toe and heel: a line
    assert out["dcm_error_m_sagittal_mean"] == pytest.approx(-d_sag * e, abs=1e-5)
    assert out["dcm_error_m_lateral_outward_mean"] == pytest.approx(-d_lat * e, abs=1e-5)
    assert out["landing_error_m_sagittal_mean"] == pytest.approx(0.0, abs=1e-9)  # landed on the plan
    assert out["c_z_m_mean"] == pytest.approx(9.81 / OMEGA ** 2, abs=1e-4)
    assert out["t_star_at_bound_fraction"] == 0.0  # T = 0.22, inside (0.18, 0.30)
    assert out["touchdown_early_s_mean"] == pytest.approx(0.0, abs=1e-9)
    assert out["step_length_m_mean"] == pytest.approx(0.05, abs=1e-9)
    assert out["step_width_m_mean"] == pytest.approx(0.14, abs=1e-9)


def test_a_touchdown_before_the_planned_end_is_measured_and_the_dcm_error_stays_the_models():
    """Steps ending 12 ms before T*: the diagnostics report 12 ms early; the DCM error (measured against (5b) at
    the actual duration) stays zero on the exact LIPM: an early contact is a timing error, not a model error."""
    out = _walk(0.0, 0.0, 0.2, early=0.012).summary(skip=1)
    assert out["touchdown_early_s_mean"] == pytest.approx(0.012, abs=1e-9)
    assert abs(out["dcm_error_m_sagittal_mean"]) < 1e-9 and abs(out["dcm_error_m_lateral_outward_mean"]) < 1e-9


def test_no_offset_no_error():
    out = _walk(0.0, 0.0, 0.3).summary(skip=1)
    assert abs(out["dcm_error_m_sagittal_mean"]) < 1e-9 and abs(out["dcm_error_m_lateral_outward_mean"]) < 1e-9
