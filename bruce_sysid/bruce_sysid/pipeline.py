"""`bruce sysid run|fit`: the whole identification pipeline with a report.

  run   optimise an excitation, simulate it on a hung "true" robot (leg links +-10 %),
        identify, validate on held-out data, write the identified model and the report
  fit   identify from a recorded bag of the hung real robot (/joint_states: position,
        velocity, effort) -- the same estimation and outputs
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from bruce_description import model as desc

from . import core


def write_identified_mjcf(robot: core.HungRobot, psi: np.ndarray, path: Path,
                          torso_psi: np.ndarray | None = None) -> Path:
    """The nominal MJCF with every leg link's inertial replaced by the identified one, and the
    torso's when ``torso_psi`` is given (the floating-base stage; hung, it keeps its nominal values).
    bruce_description loads it like the nominal file (RobotModel(path)); the controllers take it
    through their `model_file` parameter."""
    import pinocchio as pin

    spec = robot.robot.mj_spec()
    bodies = [(core.link_body(joint), psi[10 * i:10 * i + 10]) for i, joint in enumerate(robot.link_names)]
    if torso_psi is not None:
        bodies.append((desc.BASE_BODY, torso_psi))
    for name, p in bodies:
        inertia = pin.Inertia.FromDynamicParameters(np.asarray(p, dtype=float))
        body = spec.body(name)
        c = np.asarray(inertia.inertia)  # about the CoM, in the body frame
        body.explicitinertial = True
        body.mass = float(inertia.mass)
        body.ipos = np.asarray(inertia.lever, dtype=float)
        body.iquat = [1.0, 0.0, 0.0, 0.0]
        body.fullinertia = [c[0, 0], c[1, 1], c[2, 2], c[0, 1], c[0, 2], c[1, 2]]
    spec.compile()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(spec.to_xml())
    return path


def write_true_mjcf(robot: core.HungRobot, scales: dict, path: Path) -> Path:
    """The simulated "true" robot: the nominal MJCF with each listed link's mass and inertia
    scaled (CoM kept). The sim node takes it through its `model_file` parameter."""
    spec = robot.robot.mj_spec()
    for name, k in scales.items():
        body = spec.body(name)
        body.mass = body.mass * k
        full = np.asarray(body.fullinertia, dtype=float)
        if np.all(np.isfinite(full)):
            body.fullinertia = full * k
        else:
            body.inertia = np.asarray(body.inertia) * k
    spec.compile()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(spec.to_xml())
    return path


def recording_from_bag(bag: Path) -> core.Recording:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    bag = Path(bag)
    path = bag if bag.suffix == ".mcap" else sorted(bag.glob("*.mcap"))[0]
    t, q, dq, tau = [], [], [], []
    index = None
    with open(path, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        for _s, _c, _m, msg in reader.iter_decoded_messages(topics=["/joint_states"], log_time_order=True):
            if index is None:
                index = [list(msg.name).index(n) for n in desc.JOINT_NAMES]
            t.append(msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9)
            q.append(np.asarray(msg.position)[index])
            dq.append(np.asarray(msg.velocity)[index] if len(msg.velocity) else np.zeros(desc.N_JOINTS))
            tau.append(np.asarray(msg.effort)[index])
    if len(t) < 100:
        raise ValueError(f"{bag}: fewer than 100 /joint_states messages")
    return core.Recording(np.asarray(t), np.asarray(q), np.asarray(tau), np.asarray(dq), {"source": str(bag)})


def split(arrays, train: float = 2 / 3) -> tuple[tuple, tuple]:
    """The first ``train`` of every array for fitting, the rest held out."""
    k = int(len(arrays[0]) * train)
    return tuple(x[:k] for x in arrays), tuple(x[k:] for x in arrays)


def evaluate(robot, prepared, lam: float, truth: np.ndarray | None, solver: str) -> dict:
    """Identify from ``core.prepare``'s (t, q, dq, ddq, tau) and score on the held-out third."""
    train, test = split(prepared[1:])
    t0 = time.perf_counter()
    ident = core.identify(robot, *train, lam=lam, solver=solver)
    solve_s = time.perf_counter() - t0

    def rmse(psi, damp=None):
        e = core.predict(robot, psi, *test[:3], damp) - test[3]
        return float(np.sqrt(np.mean(e ** 2)))

    basis = core.identifiable_basis(robot.stacked(*train[:3]))[0]
    out = {"samples_train": len(train[0]), "samples_test": len(test[0]), "solve_s": round(solve_s, 2),
           "rank": ident.rank, "n_params": int(10 * robot.n), "condition_identifiable": ident.condition,
           "solver": ident.solver, "status": ident.status, "min_pseudo_inertia_eig": ident.min_pseudo_inertia_eig,
           "physically_consistent": bool(ident.min_pseudo_inertia_eig > 0.0),
           "heldout_rmse_nominal": rmse(robot.psi0), "heldout_rmse_identified": rmse(ident.psi, ident.damping),
           "damping_identified": ident.damping.tolist()}
    links = []
    for i, name in enumerate(robot.link_names):
        row = {"link": core.link_body(name), "mass_nominal": float(robot.psi0[10 * i]),
               "mass_identified": float(ident.psi[10 * i]),
               "com_identified": (ident.psi[10 * i + 1:10 * i + 4] / ident.psi[10 * i]).tolist()}
        if truth is not None:
            row["mass_true"] = float(truth[10 * i])
        links.append(row)
    out["links"] = links
    if truth is not None:
        out["heldout_rmse_true"] = rmse(truth)
        out["param_error_identifiable_nominal"] = float(np.linalg.norm(basis.T @ (robot.psi0 - truth)))
        out["param_error_identifiable_identified"] = float(np.linalg.norm(basis.T @ (ident.psi - truth)))
        out["mass_error_sum_nominal"] = float(np.abs(robot.psi0[0::10] - truth[0::10]).sum())
        out["mass_error_sum_identified"] = float(np.abs(ident.psi[0::10] - truth[0::10]).sum())
    return out, ident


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
    from . import floating

    fr = floating.FloatingRobot()
    t0 = time.perf_counter()
    say(f"floating base: the true robot (torso x {scales.get(desc.BASE_BODY, 1.0):.2f}) walking a {duration:.0f} s "
        "tour")
    rec = floating.simulate_walking(str(true_path), duration, noise=noise, seed=seed)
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
    from bruce_bringup.inproc import InprocRunner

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
    from bruce_bringup.cli import _demo_pushes
    from bruce_bringup.scenario import Scenario, metrics, run_inproc

    out = {}
    for name, ctrl in _controller_runs(include_true, identified_model, true_model):
        rows = []
        for seed in seeds:
            sc = Scenario(duration=duration, commands=[(0.0, 0.3, 0.0, 0.0)], pushes=_demo_pushes(),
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


def fit(bag: Path, out_dir: Path, lam: float = 1e-4, solver: str = "CLARABEL") -> dict:
    robot = core.HungRobot()
    report, ident = evaluate(robot, core.prepare(recording_from_bag(bag)), lam, None, solver)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    report["model_file"] = str(write_identified_mjcf(robot, ident.psi, out_dir / "bruce_identified.xml"))
    (out_dir / "sysid.json").write_text(json.dumps(report, indent=2))
    print(f"bruce sysid fit: held-out RMSE nominal {report['heldout_rmse_nominal']:.4f}, identified "
          f"{report['heldout_rmse_identified']:.4f} N m -> {out_dir / 'sysid.json'}")
    return report
