"""config/slip.yaml holds the code defaults: every value in it equals the default that the
node declaring the parameter (sim, planner, recorder) declares, read from the nodes
themselves, so that the file and a node started without it behave the same."""

import math

import pytest
import yaml
from support.domains import any_domain

rclpy = pytest.importorskip("rclpy")

from slip_ros.resources import DEFAULT_PARAMS, config_file  # noqa: E402

pytestmark = pytest.mark.ros


@pytest.fixture(scope="module")
def declared(tmp_path_factory):
    """parameter name -> {node name: declared default}, from nodes started with no
    parameter file and no overrides."""
    import os

    from slip_ros.nodes.planner import Planner
    from slip_ros.nodes.recorder import Recorder
    from slip_ros.nodes.sim import SlipSim

    context = rclpy.Context()
    rclpy.init(args=[], context=context, domain_id=any_domain(1, 100))
    cwd = os.getcwd()
    os.chdir(tmp_path_factory.mktemp("defaults"))  # the recorder opens its bag here
    nodes = []
    try:
        bare = rclpy.create_node("bare", context=context)  # rclpy's own parameters
        own = set(bare._parameters)
        bare.destroy_node()
        for cls in (SlipSim, Planner, Recorder):
            nodes.append(cls(context=context))
        out = {}
        for node in nodes:
            for name, param in node._parameters.items():
                if name not in own:
                    out.setdefault(name, {})[node.get_name()] = param.value
        yield out
    finally:
        os.chdir(cwd)
        for node in nodes:
            if hasattr(node, "close"):
                node.close()
            else:
                node.destroy_node()
        rclpy.try_shutdown(context=context)


def test_every_value_in_slip_yaml_is_the_declared_default(declared):
    doc = yaml.safe_load(config_file(DEFAULT_PARAMS).read_text())
    params = doc["/**"]["ros__parameters"]
    assert params, "no parameters in slip.yaml"
    wrong = []
    for name, value in params.items():
        assert name in declared, f"slip.yaml sets {name!r}, which no node declares"
        for node, default in declared[name].items():
            same = value == default or (
                isinstance(value, (int, float))
                and isinstance(default, float)
                and math.isclose(value, default, rel_tol=0, abs_tol=0)
            )
            if not same or type(value) is not type(default):
                wrong.append(f"{name}: slip.yaml {value!r}, {node} declares {default!r}")
    assert not wrong, wrong


def test_main_parameters_are_in_slip_yaml(declared):
    """The sim's and the planner's parameters are all in the file (touchdown_angle, whose
    default is computed from the start apex, and the table path aside)."""
    params = yaml.safe_load(config_file(DEFAULT_PARAMS).read_text())["/**"]["ros__parameters"]
    missing = [
        name
        for name, nodes in declared.items()
        if ({"sim", "planner"} & nodes.keys()) and name not in params and name != "touchdown_angle"
    ]
    assert not missing, missing
