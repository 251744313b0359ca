<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS transports of the graph's nodes (every node started through panda_common.node_runner
  loads this file via panda_common.dds.use_transports("node") unless the user set a profile, a
  builtin transport or another RMW). The recorder's side is fastdds_recorder.xml.

  Why: a writer keeps each message it sends over shared memory in its own segment until every
  reader has taken it, and when the segment is full it recycles the oldest buffers a reader has
  not started on. With Fast DDS's default segment (512 KiB) the sim bridge's 1 kHz streams fill
  it in ~125 ms, so a recorder starved for a few hundred milliseconds lost every bridge stream at
  once (seen in the reach study: 0.10-0.32 s of /joint_states in 5 of 390 bags while the
  controller's commands went on). 16 MiB hold over 3 s of the bridge's streams with a 30 Hz
  128x128 camera (test_dds_profile stops a recorder for 2.5 s and counts every message). The
  file is sparse in /dev/shm: only the pages in use take memory.

  healthy_check_timeout_ms: a node's own shared-memory port (where writers queue what it reads) is
  declared dead, and everything queued in it dropped, when its listener has not woken for this long;
  Fast DDS's default, 1000 ms, dropped every message sent to a CLAS agent stopped for 1.5-3 s, and
  in a test suite on a loaded host some sent during 0.1-0.5 s stops (test_clas_agent_node's stopped
  agent). 10 s, as the recorder's: a node starved for seconds loses nothing queued. A killed reader's
  port is found dead 10 s later instead of 1 s; its writers meanwhile queue into it and, once it is
  full, drop what they send to it alone.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>node_shm</transport_id>
      <type>SHM</type>
      <segment_size>16777216</segment_size>
      <healthy_check_timeout_ms>10000</healthy_check_timeout_ms>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>node_udp</transport_id>
      <type>UDPv4</type>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="panda_rl_node" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>node_shm</transport_id>
        <transport_id>node_udp</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>
