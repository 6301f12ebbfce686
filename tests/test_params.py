"""Parameter files validate; bad values fail with a message naming the key."""

import pytest

from bruce_bear_driver.config import DRIVER_PARAMS, SENSOR_NODE_NAME, SENSOR_PARAMS
from bruce_bear_driver.config import NODE_NAME as DRIVER_NODE
from bruce_bringup.hold_node import HOLD_PARAMS
from bruce_bringup.hold_node import NODE_NAME as HOLD_NODE
from bruce_common.params import Param, ParameterError, load_node_params, load_params_file, resolve
from bruce_estimator.config import ESTIMATOR_PARAMS
from bruce_estimator.config import NODE_NAME as ESTIMATOR_NODE
from bruce_planner.config import NODE_NAME as PLANNER_NODE
from bruce_planner.config import PLANNER_PARAMS
from bruce_sim.config import NODE_NAME as SIM_NODE
from bruce_sim.config import SIM_PARAMS
from bruce_viz.config import STATE_PUBLISHER_NODE, STATE_PUBLISHER_PARAMS
from bruce_wbc.config import NODE_NAME as WBC_NODE
from bruce_wbc.config import WBC_PARAMS

from .conftest import PARAMS

SCHEMAS = [(SIM_NODE, SIM_PARAMS, "sim.yaml"), (HOLD_NODE, HOLD_PARAMS, "hold.yaml"),
           (ESTIMATOR_NODE, ESTIMATOR_PARAMS, "estimator.yaml"), (PLANNER_NODE, PLANNER_PARAMS, "planner.yaml"),
           (WBC_NODE, WBC_PARAMS, "wbc.yaml"), (DRIVER_NODE, DRIVER_PARAMS, "bear_driver.yaml"),
           (SENSOR_NODE_NAME, SENSOR_PARAMS, "sensor_board.yaml"),
           (STATE_PUBLISHER_NODE, STATE_PUBLISHER_PARAMS, "state_publisher.yaml")]


@pytest.mark.parametrize("node,schema,fname", SCHEMAS)
def test_params_files_are_complete_and_valid(node, schema, fname):
    values = load_node_params(node, schema, PARAMS / fname)
    assert set(values) == {p.name for p in schema}


@pytest.mark.parametrize("node,schema,fname", SCHEMAS)
def test_params_file_defaults_match_the_declared_defaults(node, schema, fname):
    values = load_params_file(PARAMS / fname, node)
    for p in schema:
        if p.shared:  # graph-wide: in common.yaml, checked below
            assert p.name not in values, f"{p.name} belongs in common.yaml"
            continue
        assert values[p.name] == p.default, p.name


def test_common_file_holds_every_shared_parameter_at_its_default():
    from bruce_common.params import COMMON_FILE, SHARED_PARAMS

    values = load_params_file(PARAMS / COMMON_FILE, "/**")
    assert set(values) == {p.name for p in SHARED_PARAMS}
    for p in SHARED_PARAMS:
        assert values[p.name] == p.default, p.name


def test_a_missing_key_takes_its_default_and_require_all_names_it():
    values = load_params_file(PARAMS / "sim.yaml", SIM_NODE)
    del values["physics_dt"]
    assert resolve(SIM_NODE, SIM_PARAMS, values)["physics_dt"] == next(p.default for p in SIM_PARAMS
                                                                         if p.name == "physics_dt")
    with pytest.raises(ParameterError, match=r"bruce_sim\.physics_dt: missing"):
        resolve(SIM_NODE, SIM_PARAMS, values, require_all=True)


# --- what a node process is started with (issue 15.6): one rule for the nodes and the in-process loader -----
def _sources(tmp_path, text: str, *extra: str):
    from bruce_common.params import check_parameter_sources

    f = tmp_path / "p.yaml"
    f.write_text(text)
    check_parameter_sources({PLANNER_NODE: PLANNER_PARAMS}, ["prog", "--ros-args", "--params-file", str(f), *extra])


@pytest.mark.parametrize("text,extra,match", [
    ("bruce_planner:\n  ros__parameters:\n    max_vxx: 0.3\n", (), r"bruce_planner\.max_vxx: unknown parameter"),
    ("bruce_plannr:\n  ros__parameters:\n    max_vx: 0.3\n", (), r"section 'bruce_plannr' names no node"),
    ("/**:\n  ros__parameters:\n    no_such_key: 1\n", (), r"no_such_key: no node of this process declares it"),
    ("bruce_planner: [\n", (), r"not valid YAML \(line 2\)"),
    ("bruce_planner:\n  nothing: 1\n", (), r"has no ros__parameters"),
    ("", ("-p", "max_vxx:=0.3"), r"-p max_vxx: no node of this process declares it"),
    ("", ("-p", "bruce_planner:foo:=1"), r"-p bruce_planner:foo: unknown parameter"),
])
def test_parameter_sources_of_a_node_process_are_checked(tmp_path, text, extra, match):
    with pytest.raises(ParameterError, match=match):
        _sources(tmp_path, text, *extra)


def test_good_parameter_sources_pass(tmp_path):
    _sources(tmp_path, "bruce_planner:\n  ros__parameters:\n    max_vx: 0.3\n/**:\n  ros__parameters:\n"
             "    control_rate_hz: 500.0\n    use_sim_time: true\n", "-p", "max_vx:=0.4", "-p", "use_sim_time:=true")


def test_a_missing_parameter_file_is_one_line_naming_it(tmp_path):
    from bruce_common.params import check_parameter_sources

    with pytest.raises(ParameterError, match=r"nope\.yaml: cannot read the parameter file"):
        check_parameter_sources({PLANNER_NODE: PLANNER_PARAMS}, ["--ros-args", "--params-file",
                                                                 str(tmp_path / "nope.yaml")])


def test_node_processes_refuse_an_unknown_key_and_take_overrides_on_the_defaults(ros_domain, tmp_path):
    import subprocess
    import sys

    bad = tmp_path / "bad.yaml"
    bad.write_text("bruce_planner:\n  ros__parameters:\n    max_vxx: 0.3\n")
    for args in (["--params-file", str(bad)], ["-p", "max_vxx:=0.3"]):
        out = subprocess.run([sys.executable, "-m", "bruce_planner.node", "--ros-args", *args], capture_output=True,
                             text=True, timeout=60)
        assert out.returncode == 2 and "max_vxx" in out.stderr and "Traceback" not in out.stderr, out.stderr
    # an override on top of the defaults (no file): the node starts and runs until stopped
    proc = subprocess.Popen([sys.executable, "-m", "bruce_planner.node", "--ros-args", "-p", "max_vx:=0.3"],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        with pytest.raises(subprocess.TimeoutExpired):
            proc.wait(timeout=4.0)
    finally:
        proc.terminate()
        out, _ = proc.communicate(timeout=10)
    assert "parameter error" not in out and proc.returncode == 0, out


@pytest.mark.parametrize("key,value,match", [
    ("physics_dt", "fast", "expected a number"),
    ("physics_dt", -1.0, "below the minimum"),
    ("physics_dt", float("nan"), "must be finite"),
    ("terrain", "lava", "not one of"),
    ("sensor_noise", 1, "expected true/false"),
    ("seed", 1.5, "expected an integer"),
])
def test_bad_values_are_rejected_with_the_key(key, value, match):
    values = load_params_file(PARAMS / "sim.yaml", SIM_NODE)
    values[key] = value
    with pytest.raises(ParameterError, match=rf"bruce_sim\.{key}: .*{match}"):
        resolve(SIM_NODE, SIM_PARAMS, values)


@pytest.mark.parametrize("node,schema,values,match", [
    (PLANNER_NODE, PLANNER_PARAMS, {"t_min": 0.25}, r"bruce_planner\.t_min: 0\.25 must be <= bruce_planner\.t_nom"),
    (PLANNER_NODE, PLANNER_PARAMS, {"t_max": 0.2}, r"bruce_planner\.t_nom: 0\.22 must be <= bruce_planner\.t_max"),
    (PLANNER_NODE, PLANNER_PARAMS, {"step_width_min": 0.3}, r"step_width_min: 0\.3 must be <= .*step_width_max"),
    (WBC_NODE, WBC_PARAMS, {"f_min": 50.0, "f_max": 40.0}, r"bruce_wbc\.f_min: 50\.0 must be <= bruce_wbc\.f_max"),
    (WBC_NODE, WBC_PARAMS, {"rearm_tilt": 0.7854}, r"bruce_wbc\.rearm_tilt: .* must be < bruce_wbc\.fall_tilt"),
    (DRIVER_NODE, DRIVER_PARAMS, {"position_max": [0.0] * 3 + [-3.0] + [0.0] * 6},
     r"bruce_bear_driver\.position_min\[3\]: -2\.5 must be < bruce_bear_driver\.position_max\[3\] \(-3\.0\)"),
])
def test_cross_field_relations_are_checked_naming_both_keys(node, schema, values, match):
    """Each value can be in its own range and the set still wrong: t_min <= t_nom <= t_max, f_min <= f_max,
    rearm_tilt < fall_tilt, the step width bounds, the joint limits. The defaults satisfy them all."""
    resolve(node, schema, {})
    with pytest.raises(ParameterError, match=match):
        resolve(node, schema, values)


def test_unknown_key_is_an_error():
    values = load_params_file(PARAMS / "sim.yaml", SIM_NODE)
    values["physcis_dt"] = 0.001
    with pytest.raises(ParameterError, match=r"bruce_sim\.physcis_dt: unknown"):
        resolve(SIM_NODE, SIM_PARAMS, values)


def test_float_array_length_and_values():
    p = Param("gains", "float_array", [1.0, 2.0, 3.0], "gains", min=0.0, length=3)
    assert p.check("n", [1, 2, 3]) == [1.0, 2.0, 3.0]
    with pytest.raises(ParameterError, match="expected 3 values"):
        p.check("n", [1.0, 2.0])
    with pytest.raises(ParameterError, match="below the minimum"):
        p.check("n", [1.0, -2.0, 3.0])


def test_parameter_docs_are_generated_from_the_schemas():
    import subprocess
    import sys

    from .conftest import ROOT

    res = subprocess.run([sys.executable, str(ROOT / "scripts" / "gen_param_docs.py"), "--check"], timeout=60)
    assert res.returncode == 0, "docs/parameters.md is stale: run scripts/gen_param_docs.py"


def test_an_empty_list_default_is_declared_with_its_element_type(ros_domain):
    """cpu_affinity defaults to [] (no pinning): declared from the bare default, rclpy took it for a byte array
    and refused every process's `cpu_affinity: [1]` from a file (the real-time settings could not be used)."""
    import rclpy
    from rclpy.context import Context
    from rclpy.parameter import Parameter

    from bruce_common.params import REALTIME_PARAMS, declare_and_load

    ctx = Context()
    rclpy.init(context=ctx)
    try:
        given = rclpy.create_node("affinity_given", context=ctx,
                                  parameter_overrides=[Parameter("cpu_affinity", value=[0, 1])])
        assert declare_and_load(given, REALTIME_PARAMS)["cpu_affinity"] == [0, 1]
        bare = rclpy.create_node("affinity_default", context=ctx)
        assert declare_and_load(bare, REALTIME_PARAMS) == {"cpu_affinity": [], "sched_fifo_priority": 0,
                                                          "lock_memory": False}
        given.destroy_node()
        bare.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)


def test_resolved_parameters_are_read_only_with_attribute_access_and_replace_revalidates():
    import copy
    import json
    import pickle

    p = load_node_params(WBC_NODE, WBC_PARAMS, PARAMS / "wbc.yaml")
    assert p.torso_kp == p["torso_kp"] == [500.0, 500.0, 200.0]
    with pytest.raises(AttributeError, match=r"bruce_wbc\.torso_kpp: no such parameter"):
        _ = p.torso_kpp
    for write in (lambda: p.__setitem__("f_min", 2.0), lambda: setattr(p, "f_min", 2.0), lambda: p.update(f_min=2.0),
                  lambda: p.pop("f_min"), lambda: p.__delitem__("f_min")):
        with pytest.raises(TypeError, match="read-only"):
            write()
    q = p.replace(f_min=2.0)
    assert q.f_min == 2.0 and p.f_min == 1.0
    with pytest.raises(ParameterError, match=r"bruce_wbc\.f_min: 50\.0 must be <= bruce_wbc\.f_max"):
        p.replace(f_min=50.0, f_max=40.0)  # the relations too
    with pytest.raises(ParameterError, match="unknown parameter"):
        p.replace(f_mni=2.0)
    back = pickle.loads(pickle.dumps(p))  # sweeps send parameters to their workers
    assert back == p and back.node == "bruce_wbc" and back.fall_tilt == p.fall_tilt
    assert copy.deepcopy(p) == p and json.loads(json.dumps(p)) == dict(p) and {**p} == dict(p)
