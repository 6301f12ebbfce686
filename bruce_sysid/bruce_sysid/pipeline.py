"""The identification pipeline's estimation and outputs (no simulation of the walking robot here):

  fit   identify from a recorded bag of the hung real robot (/joint_states: position, velocity, effort),
        validate on held-out data, write the identified model and the report (`bruce sysid fit`)

and the pieces `bruce sysid run` (bruce_experiments.sysid_demo, on a simulated true robot) shares with it:
the held-out evaluation, the identified and true model files.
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
