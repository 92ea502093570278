<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS (2.14, as in ROS 2 Jazzy) profile for a reader outside the graph (issue #19; doc/running.md, "Readers
  outside the graph"): every data reader of the process listens on UDP at 127.0.0.1 alone, never on Fast DDS's
  shared-memory transport. A frozen process (SIGSTOP, Ctrl-Z, a debugger) then cannot hold a writer of the graph in
  its publish: with shared memory, a writer waits on the frozen reader's port, 2 s at a time (eProsima/Fast-DDS#6117),
  which bench/observers.py measured at 0.51x the unobserved rate; with this profile 0.99x. The live view uses it
  unless a profile file is set already (FASTRTPS_DEFAULT_PROFILES_FILE); an observer of your own can too:
  export FASTRTPS_DEFAULT_PROFILES_FILE=<share>/adaptive_pendulum/config/fastdds_observer.xml
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <data_reader profile_name="adaptive_pendulum_observer_reader" is_default_profile="true">
      <unicastLocatorList>
        <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
      </unicastLocatorList>
    </data_reader>
    <!-- rmw's own graph reader asks for a unique port of its own, which Fast DDS refuses beside specific locators:
         its topic's profile keeps the defaults -->
    <data_reader profile_name="ros_discovery_info"/>
    <data_reader profile_name="rt/ros_discovery_info"/>
  </profiles>
</dds>
