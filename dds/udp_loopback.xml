<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS 2.14 default profile our launchers set (FASTRTPS_DEFAULT_PROFILES_FILE, centauro_payload_walk/ros_env.py)
  so user data between the graph's processes goes over UDP on 127.0.0.1, never through another process's
  shared-memory port: a node killed while it held such a port's lock froze every writer into that port
  (README "Faults", regenerate_port).

  Why a locator list and not a transport list: rmw_fastrtps (Jazzy) under ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
  replaces the transports (use_builtin_transports=false, appends a shared-memory and a UDPv4 transport), but it keeps
  the participant's defaultUnicastLocatorList from this profile. Every DataReader and DataWriter rmw_fastrtps creates
  has empty locator lists, so it listens where the participant's default list says: here UDPv4 127.0.0.1 only (the
  port is left to Fast DDS, port 0 = the RTPS user-unicast port of the participant). Discovery is UDP already
  (rmw_fastrtps sets one UDPv4 metatraffic locator). The shared-memory transport stays registered but no endpoint
  announces a shared-memory locator, so no process maps another's fastrtps_port* segment.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="centauro_payload_walk_udp_loopback" is_default_profile="true">
    <rtps>
      <defaultUnicastLocatorList>
        <locator>
          <udpv4>
            <address>127.0.0.1</address>
          </udpv4>
        </locator>
      </defaultUnicastLocatorList>
    </rtps>
  </participant>
</profiles>
