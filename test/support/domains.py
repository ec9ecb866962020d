"""Quiet ROS domains for the tests that start nodes: a random ROS_DOMAIN_ID no other node
uses, the environment set to one while a module runs, an rclpy context in one."""

import contextlib
import os
import random
import time


def worker_range(low: int, high: int) -> tuple[int, int]:
    """The part of the domains [low, high] this pytest-xdist worker draws from (all of them
    without xdist): two workers never pick the same domain."""
    count = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1"))
    worker = os.environ.get("PYTEST_XDIST_WORKER", "gw0")
    index = int(worker[2:]) if worker.startswith("gw") else 0
    size = (high - low + 1) // count
    if size < 1:
        raise ValueError(f"domains {low}..{high} cannot be shared by {count} workers")
    return low + index * size, low + (index + 1) * size - 1


def any_domain(low: int, high: int) -> int:
    """A random ROS_DOMAIN_ID of this worker's part of [low, high] (worker_range)."""
    return random.SystemRandom().randint(*worker_range(low, high))


@contextlib.contextmanager
def _kept_domain_env():
    """ROS_DOMAIN_ID given back its value (or none) after the block."""
    old = os.environ.get("ROS_DOMAIN_ID")
    try:
        yield
    finally:
        if old is None:
            os.environ.pop("ROS_DOMAIN_ID", None)
        else:
            os.environ["ROS_DOMAIN_ID"] = old


@contextlib.contextmanager
def domain_env(domain):
    """ROS_DOMAIN_ID=DOMAIN in this process's environment (the nodes and processes it
    starts inherit it) while the block runs; then its old value (or none) again."""
    with _kept_domain_env():
        os.environ["ROS_DOMAIN_ID"] = str(domain)
        yield domain


@contextlib.contextmanager
def ros_context(domain):
    """An rclpy context on DOMAIN while the block runs (shut down after it)."""
    import rclpy

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain)
    try:
        yield context
    finally:
        rclpy.try_shutdown(context=context)


def visible_nodes(node) -> list[str]:
    """The names of the nodes NODE sees, hidden ones ("_" first) left out: an executable
    that ended leaves a hidden node holding its DDS participant for the participant's
    lease, 20 s (slip_ros.nodes.run.keep_participant), and the ros2 CLI's are hidden."""
    return [n for n in node.get_node_names() if not n.startswith("_")]


def quiet_domain(name):
    """rclpy context + node on a random ROS_DOMAIN_ID (1..100) where no other node is
    visible (other test runs on this machine may be using some domains)."""
    import rclpy

    rng = random.SystemRandom()
    for _ in range(8):
        os.environ["ROS_DOMAIN_ID"] = str(rng.randint(*worker_range(1, 100)))
        context = rclpy.Context()
        rclpy.init(context=context)
        node = rclpy.create_node(name, context=context)
        time.sleep(0.5)  # discovery of whatever else lives in this domain
        if visible_nodes(node) == [name]:
            return context, node
        node.destroy_node()
        rclpy.shutdown(context=context)
    raise RuntimeError("no quiet ROS domain found among 8 random ones")


@contextlib.contextmanager
def quiet_domain_node(name):
    """quiet_domain for a module fixture: yields the node; then destroys it, shuts its
    context down and gives ROS_DOMAIN_ID back its old value."""
    import rclpy

    with _kept_domain_env():
        context, node = quiet_domain(name)
        try:
            yield node
        finally:
            node.destroy_node()
            rclpy.shutdown(context=context)


def quiet_domain_id(low: int = 101, high: int = 119) -> int:
    """A random ROS_DOMAIN_ID in [low, high] where no node is visible (other test runs on
    this machine may use some of them)."""
    import rclpy

    rng = random.SystemRandom()
    for _ in range(8):
        domain = rng.randint(*worker_range(low, high))
        context = rclpy.Context()
        rclpy.init(context=context, domain_id=domain)
        try:
            node = rclpy.create_node("quiet_domain_probe", context=context)
            time.sleep(0.7)
            quiet = visible_nodes(node) == ["quiet_domain_probe"] and not [
                t
                for t, _ in node.get_topic_names_and_types()
                if t not in ("/rosout", "/parameter_events")
            ]
            node.destroy_node()
        finally:
            rclpy.shutdown(context=context)
        if quiet:
            return domain
    raise RuntimeError(f"no quiet ROS domain found among 8 random ones in {low}..{high}")


def quiet_domain_ids(n: int, low: int = 1, high: int = 100, other_than=()) -> list[int]:
    """N different quiet domains in [low, high] (quiet_domain_id), none of OTHER_THAN."""
    ids: list[int] = []
    while len(ids) < n:
        domain = quiet_domain_id(low, high)
        if domain not in ids and domain not in other_than:
            ids.append(domain)
    return ids
