<?xml version="1.0" encoding="UTF-8"?>
<!-- Fast DDS profile of every process a MARIO graph starts (mario_tools/ros_env.py sets
     FASTRTPS_DEFAULT_PROFILES_FILE to this file unless the environment already names one).

     Fast DDS's built-in shared-memory transport has a 512 KiB segment per participant. A
     1280x720 mono8 image is 900 KiB: the left and right images of a stereo pair, published
     back to back best-effort, did not both fit, and one of every two was lost between the
     twin and VO (measured: 100 of 200 delivered; 200 of 200 with this file). The same
     transports as the built-in set (shared memory, then UDPv4), with an 8 MiB segment: four
     HD720 stereo pairs in flight. Discovery and the domain are unchanged (ROS_DOMAIN_ID,
     ROS_AUTOMATIC_DISCOVERY_RANGE). docs/vo.md, "HD720 through the graph". -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>mario_shm</transport_id>
        <type>SHM</type>
        <segment_size>8388608</segment_size>
      </transport_descriptor>
      <transport_descriptor>
        <transport_id>mario_udp</transport_id>
        <type>UDPv4</type>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="mario_large_data" is_default_profile="true">
      <rtps>
        <useBuiltinTransports>false</useBuiltinTransports>
        <userTransports>
          <transport_id>mario_shm</transport_id>
          <transport_id>mario_udp</transport_id>
        </userTransports>
      </rtps>
    </participant>
  </profiles>
</dds>
