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
    assert p.fall_tilt == p["fall_tilt"] == 0.7854
    with pytest.raises(AttributeError, match=r"bruce_wbc\.fall_tlit: no such parameter"):
        _ = p.fall_tlit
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


# --- grouped names (issue 19.5): tasks.torso.kp, nested in the YAML file as ROS 2 groups them -------------------
def _gen_params_yaml():
    import importlib.util

    from .conftest import ROOT

    spec = importlib.util.spec_from_file_location("gen_params_yaml", ROOT / "scripts" / "gen_params_yaml.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_the_params_files_are_the_generators_text_and_wbc_yaml_is_nested():
    """Every params/*.yaml is what scripts/gen_params_yaml.py writes at the defaults; in wbc.yaml the grouped
    names are nested maps, read back (flattened) as the dotted names with the schema's defaults."""
    import yaml

    from bruce_common.params import COMMON_FILE

    gen = _gen_params_yaml()
    for name in gen.SCHEMAS:
        assert (PARAMS / f"{name}.yaml").read_text() == gen.render(name), f"params/{name}.yaml is stale"
    assert (PARAMS / COMMON_FILE).read_text() == gen.render_common()
    raw = yaml.safe_load((PARAMS / "wbc.yaml").read_text())["bruce_wbc"]["ros__parameters"]
    assert raw["tasks"]["torso"] == {"kp": [500.0, 500.0, 200.0], "kd": [25.0, 25.0, 20.0], "w": [10.0, 10.0, 10.0]}
    assert "tasks.torso.kp" not in raw and "regularisation" in raw
    flat = load_params_file(PARAMS / "wbc.yaml", WBC_NODE)
    assert set(flat) == {p.name for p in WBC_PARAMS if not p.shared}
    assert {"tasks.torso.kp", "tasks.contact.w", "tasks.swing_orientation.kd", "regularisation.qdd"} <= set(flat)
    assert all(flat[p.name] == p.default for p in WBC_PARAMS if not p.shared)


def test_the_generator_nests_any_dotted_schema_each_group_where_it_first_appears():
    gen = _gen_params_yaml()
    schema = [Param("a.x", "float", 1.0, "ax"), Param("flat", "int", 2, "f"), Param("a.b.y", "bool", True, "aby"),
              Param("a.x2", "str", "s", "ax2")]
    assert gen.param_lines(schema, indent=0) == [
        "a:", "  x: 1.0  # ax", "  b:", "    y: true  # aby", "  x2: \"s\"  # ax2", "flat: 2  # f"]
    with pytest.raises(ValueError, match="a parameter and a group"):
        gen.param_lines([Param("a", "float", 1.0, "a"), Param("a.x", "float", 1.0, "ax")])


def _wbc_file(tmp_path, old: str, new: str, last: str = ""):
    """params/wbc.yaml with one line's text replaced (the nested layout kept) and a ``last`` line appended."""
    text = (PARAMS / "wbc.yaml").read_text()
    assert text.count(old) == 1, old
    f = tmp_path / "wbc.yaml"
    f.write_text(text.replace(old, new) + last)
    return f


TORSO_KP = "        kp: [500.0, 500.0, 200.0]"  # its line in params/wbc.yaml (tasks: torso:)


@pytest.mark.parametrize("new,match", [
    (TORSO_KP + "\n        kpp: [1.0, 1.0, 1.0]",
     r"bruce_wbc\.tasks\.torso\.kpp: unknown parameter \(known in tasks\.torso: \['tasks\.torso\.kd'"),
    ("        kp: [500.0, 500.0]", r"bruce_wbc\.tasks\.torso\.kp: expected 3 values, got 2"),
    ("        kp: [500.0, -1.0, 200.0]", r"bruce_wbc\.tasks\.torso\.kp: -1\.0 is below the minimum"),
    ("        kp: fast", r"bruce_wbc\.tasks\.torso\.kp: expected a list of numbers"),
    (TORSO_KP + "\n", r"bruce_wbc\.tasks\.torso\.kp: given twice"),  # nested and dotted (last line below)
])
def test_a_bad_nested_key_or_value_is_an_error_naming_the_dotted_key(tmp_path, new, match):
    """In-process (load_node_params) and before a node process starts (check_parameter_sources, for the values a
    ParameterError at declaration): the message names node.tasks.torso.<key>."""
    from bruce_common.params import check_parameter_sources

    f = _wbc_file(tmp_path, TORSO_KP, new.rstrip("\n"), "    tasks.torso.kp: [1.0, 1.0, 1.0]\n" if new.endswith("\n")
                  else "")
    with pytest.raises(ParameterError, match=match):
        load_node_params(WBC_NODE, WBC_PARAMS, f)
    if "unknown" in match or "twice" in match:
        with pytest.raises(ParameterError, match=match.split(r" \(known")[0]):
            check_parameter_sources({WBC_NODE: WBC_PARAMS}, ["--ros-args", "--params-file", str(f)])


def test_the_nested_file_passes_the_process_check_and_dotted_overrides_are_known(tmp_path):
    from bruce_common.params import check_parameter_sources

    f = _wbc_file(tmp_path, TORSO_KP, "        kp: [400.0, 400.0, 200.0]")
    check_parameter_sources({WBC_NODE: WBC_PARAMS}, ["--ros-args", "--params-file", str(f), "--params-file",
                                                     str(PARAMS / "common.yaml"), "-p", "tasks.swing.kp:=[1.0,1.0,1.0]",
                                                     "-p", "bruce_wbc:regularisation.qdd:=0.001"])
    assert load_node_params(WBC_NODE, WBC_PARAMS, f).tasks.torso.kp == [400.0, 400.0, 200.0]
    with pytest.raises(ParameterError, match=r"-p bruce_wbc:tasks\.swing\.kpp: unknown parameter"):
        check_parameter_sources({WBC_NODE: WBC_PARAMS}, ["--ros-args", "-p", "bruce_wbc:tasks.swing.kpp:=1.0"])


def test_groups_are_read_only_attributes_and_replace_takes_dotted_names():
    import pickle

    p = load_node_params(WBC_NODE, WBC_PARAMS, PARAMS / "wbc.yaml")
    torso = p.tasks.torso
    assert torso is p.group("tasks.torso") and torso == {"kp": [500.0, 500.0, 200.0], "kd": [25.0, 25.0, 20.0],
                                                        "w": [10.0, 10.0, 10.0]}
    assert torso.kp == p["tasks.torso.kp"] and p.regularisation.qdd == 1e-4 and "tasks.torso.kp" in p
    with pytest.raises(AttributeError, match=r"bruce_wbc\.tasks\.torso\.kpp: no such parameter"):
        _ = torso.kpp
    with pytest.raises(AttributeError, match=r"bruce_wbc\.tasks\.torsoo: no such parameter"):
        p.group("tasks.torsoo")
    with pytest.raises(AttributeError, match=r"bruce_wbc\.tasks\.torso\.kp: a parameter, not a group"):
        p.group("tasks.torso.kp")
    for write in (lambda: setattr(torso, "kp", [1.0] * 3), lambda: torso.__setitem__("kp", [1.0] * 3),
                  lambda: setattr(p.tasks, "torso", {}), lambda: setattr(p, "tasks", {}), lambda: torso.pop("kp"),
                  lambda: torso.replace(kp=[1.0] * 3)):
        with pytest.raises(TypeError, match="read-only|replace on the whole set"):
            write()
    q = p.replace({"tasks.torso.kp": [1.0, 2.0, 3.0]}, f_min=2.0)
    assert q.tasks.torso.kp == [1.0, 2.0, 3.0] and q.f_min == 2.0 and p.tasks.torso.kp == [500.0, 500.0, 200.0]
    assert p.replace(**{"tasks.torso.kd": [1.0, 1.0, 1.0]}).tasks.torso.kd == [1.0, 1.0, 1.0]
    with pytest.raises(ParameterError, match=r"bruce_wbc\.tasks\.torso\.kp: expected 3 values"):
        p.replace({"tasks.torso.kp": [1.0]})
    back = pickle.loads(pickle.dumps(p))
    assert back == p and back.tasks.torso == torso and back.replace(f_min=2.0) == p.replace(f_min=2.0)
    g = pickle.loads(pickle.dumps(torso))
    assert g == torso and g.prefix == "tasks.torso." and g.kp == torso.kp
    with pytest.raises(ValueError, match="both a parameter and a group"):
        resolve("n", [Param("a", "float", 1.0, "a"), Param("a.b", "float", 1.0, "ab")], {})
    with pytest.raises(ValueError, match="may not be an attribute"):
        resolve("n", [Param("items.b", "float", 1.0, "ib")], {})


def test_rclpy_declares_the_dotted_names_from_the_nested_file(ros_domain, tmp_path):
    """What a node process does (a real rcl parses --params-file): the nested maps arrive as dotted overrides
    that declare_and_load declares as they are."""
    import rclpy
    from rclpy.context import Context

    from bruce_common.params import declare_and_load

    f = _wbc_file(tmp_path, TORSO_KP, "        kp: [450.0, 460.0, 190.0]")
    ctx = Context()
    rclpy.init(args=["prog", "--ros-args", "--params-file", str(f), "--params-file", str(PARAMS / "common.yaml")],
               context=ctx)
    try:
        node = rclpy.create_node(WBC_NODE, context=ctx)
        p = declare_and_load(node, WBC_PARAMS)
        assert p.tasks.torso.kp == [450.0, 460.0, 190.0] and p.tasks.swing.w == [1000.0] * 3
        assert list(node.get_parameter("tasks.torso.kp").value) == [450.0, 460.0, 190.0]
        node.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)
