<?xml version="1.0" encoding="UTF-8"?>
<!-- Fast DDS profile for the robot's hosts (NUC and Jetson): discovery only with the static
     peers below, only on the robot's own interface, no multicast. One copy per host: set
     ROBOT_IFACE to that host's interface on the robot link and keep the same peer list on
     both. Used with ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT (rmw then leaves discovery
     to this file) and FASTRTPS_DEFAULT_PROFILES_FILE=/etc/mario/fastdds_robot.xml.
     See docs/hw.md ("Two computers, one graph"). -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>robot_udp</transport_id>
        <type>UDPv4</type>
        <!-- announce to this many participants (processes) per peer host: a graph has ~10 -->
        <maxInitialPeersRange>32</maxInitialPeersRange>
        <interfaces>
          <allowlist>
            <interface name="ROBOT_IFACE" netmask_filter="AUTO"/>
          </allowlist>
        </interfaces>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="mario_robot" is_default_profile="true">
      <rtps>
        <useBuiltinTransports>false</useBuiltinTransports>
        <userTransports><transport_id>robot_udp</transport_id></userTransports>
        <builtin>
          <!-- a unicast metatraffic locator and no multicast one: no multicast discovery -->
          <metatrafficUnicastLocatorList>
            <locator><udpv4><address>SELF_ADDRESS</address></udpv4></locator>
          </metatrafficUnicastLocatorList>
          <initialPeersList>
            <locator><udpv4><address>NUC_ADDRESS</address></udpv4></locator>
            <locator><udpv4><address>JETSON_ADDRESS</address></udpv4></locator>
          </initialPeersList>
        </builtin>
      </rtps>
    </participant>
  </profiles>
</dds>
