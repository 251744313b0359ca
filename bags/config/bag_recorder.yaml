# Parameters of bag_recorder (./run.sh bag_recorder --ros-args --params-file bags/config/bag_recorder.yaml -p output:=bags/my_run).
bag_recorder:
  ros__parameters:
    output: ""              # bag directory to create; "" = bags/recordings/rosbag2_<date>
    storage: mcap           # mcap | sqlite3
    # Topics to record; ["*"] records every topic seen on the graph. These are what bag_metrics reads, and THOR's estimate.
    topics: ["/joint_states", "/policy/action", "/controller/state", "/panda/torque_command", "/goal",
             "/sim/events", "/sim/status", "/sim/ground_truth/ee_pose", "/sim/ground_truth/object_pose", "/clock",
             "/tracker/object_position"]
    flush_period: 1.0       # s; a SIGKILL loses at most this much
    discovery_period: 1.0   # s between looks for new publishers
    queue_depth: 1000       # subscription history per topic
    use_sim_time: false     # true: receive times from /clock
