"""The planner's process tests: each module on a quiet ROS domain of its own."""

import pytest
from support.domains import domain_env, quiet_domain_id


@pytest.fixture(scope="module", autouse=True)
def domain():
    """A quiet domain (1..100), ROS_DOMAIN_ID while the module runs."""
    with domain_env(quiet_domain_id(1, 100)) as d:
        yield d
