"""`bruce sysid run`: system identification (eq. 1) end to end on a simulated "true" robot, with a report.

Optimise an excitation, simulate it on a hung true robot (leg links +-10 %), identify, validate on held-out
data; then the floating-base stage (the true robot walking a tour under the nominal controllers: torso and legs
together), the identified model file, and the loop closed on it (the true robot standing, and optionally
walking, under controllers on the nominal and on the identified model). The estimation itself is
bruce_sysid's (no simulation of the walking robot there); this module, in the experiments layer, drives the
in-process runner around it. `bruce sysid fit` identifies from a recorded bag instead (bruce_sysid.pipeline).
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from bruce_description import model as desc
from bruce_sysid import core, floating
from bruce_sysid.floating import FloatingRecording
from bruce_sysid.pipeline import evaluate, split, write_identified_mjcf, write_true_mjcf

DEFAULT_TOUR = ((0.0, 0.0, 0.0, 0.0), (1.0, 0.25, 0.0, 0.0), (6.0, -0.15, 0.0, 0.0), (10.0, 0.0, 0.15, 0.0),
                (14.0, 0.0, -0.15, 0.0), (18.0, 0.1, 0.0, 0.8), (22.0, 0.2, 0.1, -0.6), (26.0, 0.0, 0.0, 0.0))


RECORD_RATE_HZ = 1000.0  # the floating-base recording's control and sample rate [Hz]


def simulate_walking(true_model_file: str, duration: float = 30.0, tour=DEFAULT_TOUR, noise: bool = True,
                     seed: int = 0, progress=None, rate_hz: float = RECORD_RATE_HZ) -> FloatingRecording:
    """The true robot (``true_model_file``) standing, then walking ``tour`` ((t, vx, vy, wz)...) under
    the controllers on the nominal model, in-process; recorded at ``rate_hz``, the control rate of this
    recording (the finite-difference accelerations need a short period: 1 kHz, whatever the graph runs)."""
    from .inproc import InprocRunner

    rate = {"control_rate_hz": rate_hz}
    runner = InprocRunner(None, sim_overrides={"model_file": true_model_file, "sensor_noise": noise, "seed": seed,
                                               **rate}, wbc_overrides=rate)
    sim = runner.sim
    d = sim.data
    nj = desc.N_JOINTS
    T, Q, V, TAU, C, ACC = [], [], [], [], [], []
    walking = False
    next_report = 5.0
    while sim.time < duration and not runner.log.fell:
        t = sim.time
        cmd = [c for c in tour if c[0] <= t + 1e-9][-1]
        if not walking and (cmd[1] or cmd[2] or cmd[3]):
            runner.start_walking()
            walking = True
        runner.set_command(*cmd[1:])
        qpos, qvel = d.qpos[:7 + nj].copy(), d.qvel[:6 + nj].copy()
        contacts = sim.sensors().contacts.copy()
        runner.tick()  # one control period; sim.tau is the torque held over it
        ACC.append(sim.sensors().accel)  # the specific force of that period's last physics step
        T.append(t)
        Q.append(desc.mj_to_pin_q(qpos))
        V.append(desc.mj_to_pin_v(qpos, qvel))
        TAU.append(sim.tau.copy())
        C.append(contacts)
        if progress and sim.time >= next_report:
            next_report += 5.0
            progress(sim.time)
    if runner.log.fell:
        raise RuntimeError(f"the true robot fell at t = {sim.time:.2f} s during the floating-base recording")
    Q, V, TAU = np.asarray(Q), np.asarray(V), np.asarray(TAU)
    if noise:
        rng = np.random.default_rng(seed + 100)
        res = 0.000383  # 14-bit encoder
        Q[:, 7:] = np.round((Q[:, 7:] + rng.normal(0, 0.0002, Q[:, 7:].shape)) / res) * res
        V[:, 0:3] += rng.normal(0, 0.01, V[:, 0:3].shape)  # the estimator's velocity
        V[:, 3:6] += rng.normal(0, 0.005, V[:, 3:6].shape)  # the gyro
        TAU += rng.normal(0, 0.03, TAU.shape)
    meta = {"true_model_file": true_model_file, "tour": [list(c) for c in tour]}
    return FloatingRecording(np.asarray(T), Q, V, TAU, np.asarray(C), np.asarray(ACC), meta)



def run(out_dir: Path, duration: float = 30.0, period: float = 4.0, harmonics: int = 5, iters: int = 25,
        seed: int = 0, lam: float = 1e-4, solver: str = "CLARABEL", noise: bool = True, quiet: bool = False,
        walk: bool = False, floating_duration: float = 30.0, torso_scale: float = 1.2) -> dict:
    """Hung stage (legs), then -- with floating_duration > 0 -- the floating-base stage (the true
    robot walking a tour: torso and legs together), the identified model file and the report."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    say = (lambda *a: None) if quiet else (lambda *a: print("bruce sysid:", *a, flush=True))  # noqa: E731
    t_all = time.perf_counter()
    robot = core.HungRobot()
    lim = core.ExcitationLimits(core.DEFAULT_AMPLITUDE)
    rnd = core.random_excitation(robot, lim, period, harmonics, np.random.default_rng(seed + 1))
    tt = np.linspace(0.0, period, 200, endpoint=False)
    basis, _s = core.identifiable_basis(robot.stacked(*rnd.evaluate(tt)))
    cond_random = core.excitation_condition(robot, rnd, basis)
    say(f"identifiable parameter combinations: {basis.shape[1]} of {10 * robot.n}; random excitation "
        f"condition number {cond_random:.0f}; optimising ({iters} iterations)")
    t0 = time.perf_counter()
    exc = core.optimise_excitation(robot, lim, basis, period, harmonics, seed, iters,
                                   progress=None if quiet else (lambda i, c: print(f"  iteration {i}: "
                                                                                   f"condition {c:.1f}", flush=True)))
    opt_s = time.perf_counter() - t0
    cond_opt = core.excitation_condition(robot, exc, basis)
    scales = core.true_robot_scales(seed)
    truth = core.true_psi(robot, scales)
    if torso_scale != 1.0:
        scales[desc.BASE_BODY] = float(torso_scale)
    say(f"optimised condition number {cond_opt:.1f} ({opt_s:.0f} s); simulating {duration:.0f} s on the hung "
        f"true robot (leg links x {sorted(set(round(v, 2) for k, v in scales.items() if k != desc.BASE_BODY))}, "
        f"torso x {scales.get(desc.BASE_BODY, 1.0):.2f})")
    t0 = time.perf_counter()
    rec = core.simulate_hung(exc, duration, scales, noise=noise, seed=seed, robot=robot)
    sim_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    prepared = core.prepare(rec)
    report, ident = evaluate(robot, prepared, lam, truth, solver)
    fit_s = time.perf_counter() - t0
    true_path = write_true_mjcf(robot, scales, out_dir / "bruce_true.xml")
    torso_psi = None
    if floating_duration > 0:
        report["floating"], psi_whole, damp_whole = floating_stage(robot, prepared[1:], true_path, scales,
                                                                   floating_duration, seed, lam, solver, noise, say)
        torso_psi = psi_whole[:10]
        ident.psi, ident.damping = psi_whole[10:], damp_whole
        report["heldout_rmse_identified_whole"] = report["floating"]["hung_heldout_rmse_whole"]
        for i, row in enumerate(report["links"]):  # the model file carries the whole-robot estimate
            row["mass_identified_hung"] = row["mass_identified"]
            row["mass_identified"] = float(ident.psi[10 * i])
            row["com_identified"] = (ident.psi[10 * i + 1:10 * i + 4] / ident.psi[10 * i]).tolist()
        report["links"].insert(0, {"link": desc.BASE_BODY, "mass_nominal": report["floating"]["torso_mass"]["nominal"],
                                   "mass_true": report["floating"]["torso_mass"]["true"],
                                   "mass_identified": float(torso_psi[0]),
                                   "com_identified": (torso_psi[1:4] / torso_psi[0]).tolist()})
        report["physically_consistent"] = bool(report["floating"]["min_pseudo_inertia_eig"] > 0.0)
    model_path = write_identified_mjcf(robot, ident.psi, out_dir / "bruce_identified.xml", torso_psi)
    report.update({
        "excitation": {"period_s": period, "harmonics": harmonics, "condition_random": cond_random,
                       "condition_optimised": cond_opt, "coefficients": exc.vector().tolist()},
        "true_scales": scales, "lambda": lam, "noise": noise, "duration_s": duration,
        "timing_s": {"optimise": round(opt_s, 1), "simulate": round(sim_s, 1), "prepare_and_identify": round(fit_s, 1),
                     "total": round(time.perf_counter() - t_all, 1)},
        "model_file": str(model_path), "true_model_file": str(true_path),
        "not_identifiable_hung": "the torso (fixed in the hung experiment): the floating-base stage identifies it",
    })
    say("closing the loop: the true robot standing, nominal vs identified model")
    report["standing_comparison"] = compare_standing(true_path, model_path)
    for k, v in report["standing_comparison"].items():
        say(f"  {k}: CoM height error {v['com_height_error_mm']:.2f} mm")
    if walk:
        say("closing the loop: the true robot walking the push scenario, nominal vs identified model (3 seeds)")
        report["walking_comparison"] = compare_walking(true_path, model_path, seeds=(0, 1, 2))
        for k, v in report["walking_comparison"].items():
            say(f"  {k}: {'FELL' if v['fell'] else 'upright'}, velocity error {v['vel_error_mps']:.3f} m/s, max tilt "
                f"{v['max_tilt_deg']:.1f} deg, swing error p50 {v['swing_err_mm_p50']:.1f} / p99 "
                f"{v['swing_err_mm_p99']:.1f} mm")
        report["timing_s"]["total"] = round(time.perf_counter() - t_all, 1)
    (out_dir / "sysid.json").write_text(json.dumps(report, indent=2))
    say(f"held-out torque RMSE: nominal {report['heldout_rmse_nominal']:.4f}, identified "
        f"{report['heldout_rmse_identified']:.4f}, true model (noise floor) {report['heldout_rmse_true']:.4f} N m; "
        f"identifiable-parameter error {report['param_error_identifiable_nominal']:.4f} -> "
        f"{report['param_error_identifiable_identified']:.4f}; all links physically consistent: "
        f"{report['physically_consistent']}; pipeline {report['timing_s']['total']:.0f} s -> {out_dir / 'sysid.json'}, "
        f"{model_path}")
    return report


def floating_stage(robot: core.HungRobot, hung_data, true_path: Path, scales: dict, duration: float,
                   seed: int, lam: float, solver: str, noise: bool, say) -> tuple[dict, np.ndarray, np.ndarray]:
    """The true robot walking a tour under the nominal controllers; the contact-projected rows
    stacked with the hung rows (floating.identify_whole); held-out errors on both."""
    fr = floating.FloatingRobot()
    t0 = time.perf_counter()
    say(f"floating base: the true robot (torso x {scales.get(desc.BASE_BODY, 1.0):.2f}) walking a {duration:.0f} s "
        "tour")
    rec = simulate_walking(str(true_path), duration, noise=noise, seed=seed)
    sim_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    fdata = floating.prepare(rec)
    n = len(fdata[0])
    ftr, fte = split(fdata)
    rows_tr, rows_te = fr.projected(*ftr), fr.projected(*fte)
    htr, hte = split(hung_data)
    psi, damp, status, cond, rank = floating.identify_whole(robot, htr, fr, rows_tr, lam, solver)
    fit_s = time.perf_counter() - t0
    truth = np.concatenate([fr.psi0[:10] * scales.get(desc.BASE_BODY, 1.0), core.true_psi(robot, scales)])
    e_h = core.predict(robot, psi[10:], *hte[:3], damp) - hte[3]
    mass = {"nominal": float(fr.psi0[0::10].sum()), "true": float(truth[0::10].sum()),
            "identified": float(psi[0::10].sum())}
    out = {"samples": n, "rows": int(len(rows_tr[1]) + len(rows_te[1])),
           "rank": rank, "condition_identifiable": cond, "status": status,
           "torso_mass": {"nominal": float(fr.psi0[0]), "true": float(truth[0]), "identified": float(psi[0])},
           "torso_com": {"nominal": (fr.psi0[1:4] / fr.psi0[0]).tolist(), "true": (truth[1:4] / truth[0]).tolist(),
                         "identified": (psi[1:4] / psi[0]).tolist()},
           "total_mass": mass,
           "projected_heldout_rmse": {"nominal": floating.projected_rmse(rows_te, fr.psi0),
                                      "identified": floating.projected_rmse(rows_te, psi, damp),
                                      "true": floating.projected_rmse(rows_te, truth)},
           "hung_heldout_rmse_whole": float(np.sqrt(np.mean(e_h ** 2))),
           "min_pseudo_inertia_eig": core.min_pseudo_inertia_eig(psi),
           "timing_s": {"simulate": round(sim_s, 1), "prepare_and_identify": round(fit_s, 1)}}
    say(f"  torso mass nominal {out['torso_mass']['nominal']:.3f}, true {out['torso_mass']['true']:.3f}, identified "
        f"{out['torso_mass']['identified']:.3f} kg; total {mass['nominal']:.3f} / {mass['true']:.3f} / "
        f"{mass['identified']:.3f} kg; projected held-out RMSE nominal "
        f"{out['projected_heldout_rmse']['nominal']:.4f}, identified {out['projected_heldout_rmse']['identified']:.4f},"
        f" true {out['projected_heldout_rmse']['true']:.4f}")
    return out, psi, damp


def _controller_runs(include_true: bool, identified_model: Path, true_model: Path) -> list:
    runs = [("nominal_model", ""), ("identified_model", str(identified_model))]
    if include_true:
        runs.append(("true_model", str(true_model)))
    return runs


def compare_standing(true_model: Path, identified_model: Path, duration: float = 3.0, settle: float = 1.0,
                     include_true: bool = True) -> dict:
    """Closing the loop at a stable equilibrium: the true (perturbed) robot standing under the controllers on
    the nominal, the identified and the true model (in-process, sensor noise on). A mass the model lacks is a
    force the inverse dynamics does not produce, so the CoM sags until the height task's PD makes it up
    (about dm g / (m Kp)): the mean CoM height error after ``settle`` s measures the model error directly.
    Standing is not chaotic, so the figure does not depend on floating-point rounding (the BLAS kernel),
    unlike a walking run's velocity."""
    from .inproc import InprocRunner

    out = {}
    for name, ctrl in _controller_runs(include_true, identified_model, true_model):
        r = InprocRunner(sim_overrides={"model_file": str(true_model), "sensor_noise": True},
                         wbc_overrides={"model_file": ctrl}, estimator_overrides={"model_file": ctrl})
        err = []
        while r.sim.time < duration and not r.log.fell:
            r.tick()
            if r.sim.time >= settle and r.stand_ref is not None:
                err.append(r.stand_ref.com_pos[2] - r.wbc.com[2])  # what the controller sees: reference - CoM
        out[name] = {"fell": r.log.fell, "com_height_error_mm": 1e3 * float(np.mean(err)),
                     "max_tilt_deg": float(max(r.log.tilt))}
    return out


def compare_walking(true_model: Path, identified_model: Path, duration: float = 10.0,
                    include_true: bool = True, seeds=(0,)) -> dict:
    """Closing the loop while walking: the true (perturbed) robot walking the paper's push scenario with the
    controllers on the nominal model, on the identified one and on the true one (the bound; in-process,
    sensor noise on), one run per seed. The velocity error of one run is chaotic (it moves with the BLAS
    kernel's rounding and the seed by about as much as the model changes it): report it per seed, decide on
    the standing comparison."""
    from .scenario import Scenario, demo_pushes, metrics, run_inproc

    out = {}
    for name, ctrl in _controller_runs(include_true, identified_model, true_model):
        rows = []
        for seed in seeds:
            sc = Scenario(duration=duration, commands=[(0.0, 0.3, 0.0, 0.0)], pushes=demo_pushes(),
                          sensor_noise=True, sim_model_file=str(true_model), model_file=ctrl, seed=seed)
            m = metrics(sc, run_inproc(sc))
            rows.append({k: m[k] for k in ("fell", "vel_error_mps", "max_tilt_deg", "swing_err_mm_p50",
                                           "swing_err_mm_p99", "steps")})
        out[name] = {"fell": any(r["fell"] for r in rows),
                     "vel_error_mps": float(np.mean([r["vel_error_mps"] for r in rows])),
                     "max_tilt_deg": max(r["max_tilt_deg"] for r in rows),
                     "swing_err_mm_p50": float(np.mean([r["swing_err_mm_p50"] for r in rows])),
                     "swing_err_mm_p99": float(np.mean([r["swing_err_mm_p99"] for r in rows])),
                     "per_seed": rows}
    return out

