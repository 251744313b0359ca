<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS transports of the recorder (bag_recorder loads this file through
  panda_common.dds.use_transports("recorder") unless the user set a profile, a builtin transport or
  another RMW). The writers' side is fastdds_node.xml.

  Why these differ from Fast DDS's defaults: a reader whose process is starved (a loaded 2-core
  host; measured by test_dds_profile with the recorder SIGSTOPped) loses messages in three ways,
  each found with a 1 kHz publisher of four streams and a 30 Hz image:
  - its shared-memory port holds at most port_queue_capacity descriptors (default 512, whatever
    the subscription's history depth); 16384 hold ~3 s of the recorder's default topics (~5 kHz);
  - a port found full, or whose waiting listener has not woken for healthy_check_timeout_ms
    (default 1000), is declared dead by the writers' watchdog and everything queued in it is
    dropped: stalls of 1.5-3 s lost the whole stall. 10 s keeps a stalled recorder's port alive;
  - the writer's segment recycles the oldest buffers a reader has not taken: that is the writers'
    segment_size (fastdds_node.xml).
  Loopback UDP stays for discovery and for processes that cannot share memory.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>recorder_shm</transport_id>
      <type>SHM</type>
      <segment_size>4194304</segment_size>
      <port_queue_capacity>16384</port_queue_capacity>
      <healthy_check_timeout_ms>10000</healthy_check_timeout_ms>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>recorder_udp</transport_id>
      <type>UDPv4</type>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="panda_rl_recorder" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>recorder_shm</transport_id>
        <transport_id>recorder_udp</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>
