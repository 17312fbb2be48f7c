<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS participant profile for camera frames between processes on one computer.

  Fast DDS's default shared-memory segment is 0.5 MB; a 640x480 rgb8 frame is 0.9 MB, so it
  falls back to UDP, where a best-effort (sensor-data QoS) sample whose fragments do not all
  arrive is lost: on a loaded machine most frames are. With a 16 MB segment the frames go
  through shared memory. The publisher (the camera driver) and the subscriber (trailnav) both
  need it: export FASTDDS_DEFAULT_PROFILES_FILE=$(trailnav ros2 --dds-profile-path) before
  starting either. UDP stays on for other computers (a laptop that views the overlay).
-->
<profiles xmlns="http://www.eprosima.com">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>trailnav_shm</transport_id>
      <type>SHM</type>
      <segment_size>16777216</segment_size>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>trailnav_udp</transport_id>
      <type>UDPv4</type>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="trailnav_large_frames" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>trailnav_shm</transport_id>
        <transport_id>trailnav_udp</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>
