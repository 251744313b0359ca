# Parameters of the sim_bridge node (./run.sh sim_bridge --ros-args --params-file sim_bridge/config/sim_bridge.yaml).
sim_bridge:
  ros__parameters:
    task: reach               # reach | push | obstacle
    profile: nominal          # nominal (training simulator) | gap (stand-in for the real robot)
    seed: 0                   # seed of the first episode
    n_obstacles: 1            # obstacle task: 1..3
    mode: lockstep            # lockstep (one 1 ms step per command) | realtime (wall-clock paced 1 kHz)
    camera_rate: 30.0         # Hz of simulated time; 0 turns the camera off
    image_width: 128          # px, 16..640
    image_height: 128         # px, 16..480
    watchdog_period: 0.020    # s without a valid command before the arm is braked
    brake_damping: [40.0, 40.0, 40.0, 40.0, 5.0, 5.0, 3.0]  # N m s/rad
    ground_truth_rate: 100.0  # Hz of simulated time, /sim/ground_truth/*
    status_rate: 10.0         # Hz of wall time, /sim/status
    lockstep_resend_timeout: 0.010  # s of wall time without a command before the same state is republished
    lockstep_require_stamp: false   # true: lockstep commands must carry the stamp of the joint state they answer
