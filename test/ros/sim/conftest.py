"""The sim's DDS tests: quiet domains, an rclpy context for the module and the harness
(support.sim_harness) a test makes its sim runs with."""

import pytest
from support.closing import closing_all
from support.domains import domain_env, quiet_domain_ids, ros_context


@pytest.fixture(scope="module")
def domains():
    """Two quiet ROS domains: [0] for this module's nodes in this process (ROS_DOMAIN_ID
    while the module runs), [1] for a sim started as a process of its own."""
    ids = quiet_domain_ids(2)
    with domain_env(ids[0]):
        yield ids


@pytest.fixture(scope="module")
def ctx(domains):
    """An rclpy context on domains[0]."""
    with ros_context(domains[0]) as context:
        yield context


@pytest.fixture
def harness(ctx):
    """make(params, policy=None, delay=0.0) -> a Harness on ctx; each closed after the test."""
    from support.sim_harness import Harness

    with closing_all(lambda *args, **kwargs: Harness(ctx, *args, **kwargs)) as make:
        yield make
