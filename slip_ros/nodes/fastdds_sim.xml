<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS profile of the sim's process (slip_ros.nodes.dds_profile.use_sim_profile).
     * Writers send their periodic heartbeat every 10 ms instead of every 3 s, so a reliable
       reader in another process acknowledges within ~10 ms and the lock-stepped sim does not
       wait 3 s per stride for it.  A writer sends periodic heartbeats only while some of its
       samples are unacknowledged.
     * The participant uses UDPv4 only, no shared memory.  A write into a shared-memory port
       takes that port's interprocess mutex, shared with every process writing to the same
       reader; with `ros2` command-line calls starting and ending beside the sim, writes
       blocked for 0.2-0.35 s with the GIL held (no CPU used: waiting on that mutex), so the
       sim froze and a command missed its window (bench/bench_margin.py).  Loopback UDP
       never blocks the writer on another process.
     * A participant announces itself 40 times at 100 ms from its start (Fast DDS: 5 times),
       then every 3 s as by default.  A participant drops what another one sends it until
       it has received that one's announcement: under `ros2 launch` the planner, started
       last, matched the sim's and the recorder's subscribers only at their next 3 s
       announcement in 4 of 10 launches (2.3-2.8 s instead of 0.2-0.6 s), as their initial
       five had ended before it started; with 4 s of announcements, in none of 10.
     Every other setting keeps its default, and rmw applies the ROS QoS of each publisher on
     top of this profile (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST makes rmw set its own
     transports, shared memory included). -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>slip_ros_udpv4</transport_id>
        <type>UDPv4</type>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="slip_ros_participant" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>slip_ros_udpv4</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
        <builtin>
          <discovery_config>
            <initialAnnouncements>
              <count>40</count>
              <period>
                <sec>0</sec>
                <nanosec>100000000</nanosec>
              </period>
            </initialAnnouncements>
          </discovery_config>
        </builtin>
      </rtps>
    </participant>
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
