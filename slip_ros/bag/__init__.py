"""rosbag2-compatible bag I/O (MCAP storage, ROS 2 Jazzy layout) without rclpy.

- :mod:`.definitions`: full ``ros2msg`` message definitions and RIHS01 type hashes;
- :mod:`.qos`: offered QoS profiles as rosbag2 stores them;
- :mod:`.metadata`: ``metadata.yaml`` version 9;
- :mod:`.writer`: :class:`BagWriter`;
- :mod:`.reader`: :class:`BagReader` over a bag's files, each a :mod:`.mcap_file` (also
  recovered when its writer was killed); :mod:`.messages`: what it hands out.
"""

from .definitions import DefinitionError, full_definition, type_hash
from .messages import BagError, BagMessage
from .qos import QosProfile
from .reader import BagReader
from .writer import BagSummary, BagWriter, TopicInfo

__all__ = [
    "BagWriter",
    "BagReader",
    "BagMessage",
    "BagSummary",
    "BagError",
    "TopicInfo",
    "QosProfile",
    "DefinitionError",
    "full_definition",
    "type_hash",
]
