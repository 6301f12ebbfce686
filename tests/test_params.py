"""Parameter files validate; bad values fail with a message naming the key."""

import pytest

from bruce_bear_driver.config import DRIVER_PARAMS, SENSOR_NODE_NAME, SENSOR_PARAMS
from bruce_bear_driver.config import NODE_NAME as DRIVER_NODE
from bruce_bringup.hold_node import HOLD_PARAMS
from bruce_bringup.hold_node import NODE_NAME as HOLD_NODE
from bruce_description.params import Param, ParameterError, load_node_params, load_params_file, resolve
from bruce_estimator.config import ESTIMATOR_PARAMS
from bruce_estimator.config import NODE_NAME as ESTIMATOR_NODE
from bruce_planner.config import NODE_NAME as PLANNER_NODE
from bruce_planner.config import PLANNER_PARAMS
from bruce_sim.config import NODE_NAME as SIM_NODE
from bruce_sim.config import SIM_PARAMS
from bruce_wbc.config import NODE_NAME as WBC_NODE
from bruce_wbc.config import WBC_PARAMS

from .conftest import PARAMS

SCHEMAS = [(SIM_NODE, SIM_PARAMS, "sim.yaml"), (HOLD_NODE, HOLD_PARAMS, "hold.yaml"),
           (ESTIMATOR_NODE, ESTIMATOR_PARAMS, "estimator.yaml"), (PLANNER_NODE, PLANNER_PARAMS, "planner.yaml"),
           (WBC_NODE, WBC_PARAMS, "wbc.yaml"), (DRIVER_NODE, DRIVER_PARAMS, "bear_driver.yaml"),
           (SENSOR_NODE_NAME, SENSOR_PARAMS, "sensor_board.yaml")]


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
    from bruce_description.params import COMMON_FILE, SHARED_PARAMS

    values = load_params_file(PARAMS / COMMON_FILE, "/**")
    assert set(values) == {p.name for p in SHARED_PARAMS}
    for p in SHARED_PARAMS:
        assert values[p.name] == p.default, p.name


def test_missing_key_is_named():
    values = load_params_file(PARAMS / "sim.yaml", SIM_NODE)
    del values["physics_dt"]
    with pytest.raises(ParameterError, match=r"bruce_sim\.physics_dt: missing"):
        resolve(SIM_NODE, SIM_PARAMS, values)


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
