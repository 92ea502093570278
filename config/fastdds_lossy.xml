<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS (2.14, as in ROS 2 Jazzy) profile for the graph across a lossy link: doc/across-machines.md.
  export FASTRTPS_DEFAULT_PROFILES_FILE=<share>/adaptive_pendulum/config/fastdds_lossy.xml on every host.

  With Fast DDS's defaults a RELIABLE sample lost on the wire waits for the writer's next heartbeat (period 3 s),
  so in lockstep one lost frame stalls every node. Here every writer announces what it holds every 5 ms and
  answers a negative acknowledgement at once, and every reader answers a heartbeat at once: a lost sample is
  resent within a few ms. History and reliability stay the graph's own (RELIABLE, KEEP_ALL; wire/qos.py): the
  ROS QoS of each publisher and subscription wins over a profile unless RMW_FASTRTPS_USE_QOS_FROM_XML is set.
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <data_writer profile_name="adaptive_pendulum_writer" is_default_profile="true">
      <times>
        <initialHeartbeatDelay><sec>0</sec><nanosec>1000000</nanosec></initialHeartbeatDelay>
        <heartbeatPeriod><sec>0</sec><nanosec>5000000</nanosec></heartbeatPeriod>
        <nackResponseDelay><sec>0</sec><nanosec>0</nanosec></nackResponseDelay>
        <nackSupressionDuration><sec>0</sec><nanosec>0</nanosec></nackSupressionDuration>
      </times>
    </data_writer>
    <data_reader profile_name="adaptive_pendulum_reader" is_default_profile="true">
      <times>
        <initialAcknackDelay><sec>0</sec><nanosec>1000000</nanosec></initialAcknackDelay>
        <heartbeatResponseDelay><sec>0</sec><nanosec>0</nanosec></heartbeatResponseDelay>
      </times>
    </data_reader>
  </profiles>
</dds>
