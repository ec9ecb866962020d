"""The planner's process tests: each module on a quiet ROS domain of its own."""
import os

import pytest
from support.domains import quiet_domain_id


@pytest.fixture(scope="module", autouse=True)
def domain():
    old = os.environ.get("ROS_DOMAIN_ID")
    os.environ["ROS_DOMAIN_ID"] = str(quiet_domain_id(1, 100))
    yield
    if old is None:
        os.environ.pop("ROS_DOMAIN_ID", None)
    else:
        os.environ["ROS_DOMAIN_ID"] = old
