"""docs/foxglove_layout.json: the Foxglove layout of the robot (Layouts > Import from file).

Panels: a 3D view (the URDF from /robot_description posed by /tf, the footholds of /footstep_markers,
following base_link in the odom frame), plots of the DCM against the stance foot and the next foothold
(x and y), the adapted step duration T* against T_nom and the phase time, the joint positions, the
diagnostics summary and the controller's status. Written in the layout format the Foxglove app exports
and imports (configById + a split tree); each panel's configuration is built with foxglove-sdk's typed
layout classes (foxglove.layouts), so every key is one the app knows.

Run ``bruce-foxglove-layout`` (or ``python -m bruce_viz.layout``) after changing it; a test checks the
committed file is its output and that every topic and field it plots exists.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from bruce_description import model as desc

LAYOUT_PATH = Path(__file__).resolve().parents[2] / "docs" / "foxglove_layout.json"
PLOT_WINDOW_S = 10.0


def _config(obj) -> dict:
    return json.loads(obj.to_json())


def _series(fl, value: str, label: str, colour: str | None = None, method: str = "receiveTime"):
    return fl.PlotSeries(value=value, label=label, enabled=True, timestamp_method=method, color=colour)


def _plot(fl, paths, y_label: str):
    return _config(fl.PlotConfig(paths=paths, show_legend=True, legend_display="floating", x_axis_val="timestamp",
                                 time_window_mode="sliding", following_view_width=PLOT_WINDOW_S,
                                 y_axis_label=y_label, is_synced=True))


def panels() -> dict[str, dict]:
    """configById: panel id -> configuration."""
    import foxglove.layouts as fl

    three_d = fl.ThreeDeeConfig(
        follow_tf="base_link", fixed_frame="odom", follow_mode="follow-position",
        camera_state=fl.ThreeDeeCameraState(distance=1.6, perspective=True, phi=65.0, theta_offset=-60.0,
                                            target_offset=(0.0, 0.0, 0.0), fovy=45.0, near=0.01, far=100.0),
        scene=fl.BaseRendererSceneSettings(transforms=fl.BaseRendererTransforms(show_label=False, axis_size=0.05)),
        topics={"/robot_description": fl.BaseRendererUrdfTopicSettings(visible=True, display_mode="visual"),
                "/footstep_markers": fl.BaseRendererRosMarkerTopicSettings(visible=True)},
        layers={"grid": fl.BaseRendererGridLayerSettings(visible=True, frame_id="odom", size=4.0, divisions=40,
                                                         line_width=0.5, color="#248eff80")},
    )
    out = {"3D!bruce": _config(three_d)}
    for axis in "xy":
        out[f"Plot!dcm_{axis}"] = _plot(fl, [
            _series(fl, f"/robot_state.dcm.{axis}", f"DCM {axis}", "#f5b400"),
            _series(fl, f"/footstep_plan.stance_foot.{axis}", f"stance foot p0 {axis}", "#2ca02c"),
            _series(fl, f"/footstep_plan.footholds[0].{axis}", f"next foothold p1 {axis}", "#1f77b4"),
            _series(fl, f"/robot_state.com_position.{axis}", f"CoM {axis}", "#9467bd"),
        ], f"{axis} [m] (odom)")
    out["Plot!timing"] = _plot(fl, [
        _series(fl, "/footstep_plan.step_duration", "T* (adapted)", "#d62728"),
        _series(fl, "/footstep_plan.nominal_duration", "T_nom", "#7f7f7f"),
        _series(fl, "/footstep_plan.elapsed", "time in step", "#17becf"),
    ], "[s]")
    out["Plot!joints"] = _plot(fl, [_series(fl, f"/joint_states.position[{i}]", name)
                                    for i, name in enumerate(desc.JOINT_NAMES)], "joint position [rad]")
    out["DiagnosticSummary!bruce"] = _config(fl.DiagnosticsSummaryConfig(topic_to_render="/diagnostics",
                                                                        sort_by_level=True))
    out["RawMessages!status"] = _config(fl.RawMessagesConfig(topic_path="/controller_status", diff_enabled=False))
    return out


def layout() -> dict:
    tree = {
        "direction": "row", "splitPercentage": 55,
        "first": {"direction": "column", "splitPercentage": 70, "first": "3D!bruce",
                  "second": {"direction": "row", "splitPercentage": 60, "first": "DiagnosticSummary!bruce",
                             "second": "RawMessages!status"}},
        "second": {"direction": "column", "splitPercentage": 50,
                   "first": {"direction": "column", "splitPercentage": 50, "first": "Plot!dcm_x",
                             "second": "Plot!dcm_y"},
                   "second": {"direction": "column", "splitPercentage": 50, "first": "Plot!timing",
                              "second": "Plot!joints"}},
    }
    return {"configById": panels(), "globalVariables": {}, "userNodes": {}, "playbackConfig": {"speed": 1.0},
            "layout": tree}


def render() -> str:
    return json.dumps(layout(), indent=2, sort_keys=True) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=LAYOUT_PATH)
    ap.add_argument("--check", action="store_true", help="exit 1 if the file is out of date")
    args = ap.parse_args(argv)
    text = render()
    if args.check:
        return 0 if args.out.exists() and args.out.read_text() == text else 1
    args.out.write_text(text)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
