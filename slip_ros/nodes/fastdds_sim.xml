<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS profile of the sim's process (slip_ros.nodes.sim_pacing.use_sim_profile):
     reliable writers send their periodic heartbeat every 10 ms instead of every 3 s, so a
     reliable reader in another process acknowledges within ~10 ms and the lock-stepped sim
     does not wait 3 s per stride for it.  A writer sends periodic heartbeats only while some
     of its samples are unacknowledged.  Every other setting keeps its default, and rmw
     applies the ROS QoS of each publisher on top of this profile. -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <data_writer profile_name="slip_ros_sim_writer" is_default_profile="true">
      <times>
        <heartbeatPeriod>
          <sec>0</sec>
          <nanosec>10000000</nanosec>
        </heartbeatPeriod>
      </times>
    </data_writer>
  </profiles>
</dds>
