# Generated from sim_bridge/parameters.yaml by `python -m panda_common.parameters --write`; do not edit.
# The defaults of sim_bridge: ros2 run panda_rl sim_bridge --ros-args --params-file sim_bridge/config/sim_bridge.yaml
sim_bridge:
  ros__parameters:
    # The scene and episodes of the first reset (a /sim/reset may switch it). [one of reach, push,
    # obstacle]
    task: reach
    # Robot profile: nominal (the training simulator), gap (the stand-in for the real robot) or
    # gap_harsh (a worse real robot: twice the identified friction, a 1 kg payload, quantised
    # encoders; sim_bridge/profiles.py). [one of nominal, gap, gap_harsh]
    profile: nominal
    # The simulated arm: panda, or fr3 (panda_common/fr3_model.py; joints fr3_joint1..7; the reach
    # scene only: push and obstacle refuse it). [one of panda, fr3]
    robot_model: panda
    # Seed of the first episode. [>= 0]
    seed: 0
    # Obstacles of the obstacle task. [in [1, 3]]
    n_obstacles: 1
    # Where the obstacle task's first obstacle sits (sim_bridge/obstacles.py): on the straight
    # start-goal segment (centred), beside it to a random side (offset), or beside it and twice the
    # size (offset_large). [one of centred, offset, offset_large]
    obstacle_layout: centred
    # The obstacle kinds the obstacle task draws from (sim_bridge/obstacles.py); a subset replays
    # chapter 7's unseen-shape test (a policy trained on two kinds, shown the third). [one of
    # cuboid, sphere, cylinder, not empty]
    obstacle_shapes: [cuboid, sphere, cylinder]
    # lockstep: one 1 ms physics step per torque command; realtime: a wall-clock paced 1 kHz loop.
    # [one of lockstep, realtime]
    mode: lockstep
    # Hz of simulated time of /camera/image_raw; 0 turns the camera off. [in [0.0, 1000.0]]
    camera_rate: 30.0
    # px of the camera image (the scenes' offscreen buffer is 640 x 480). [in [16, 640]]
    image_width: 128
    # px of the camera image. [in [16, 480]]
    image_height: 128
    # s without a valid command before the arm is braked. [>= 0.002]
    watchdog_period: 0.02
    # N m s/rad per joint of the brake the watchdog applies. [each >= 0.0, 7 values]
    brake_damping: [40.0, 40.0, 40.0, 40.0, 5.0, 5.0, 3.0]
    # Hz of simulated time of /sim/ground_truth/* (evaluation only). [> 0.0, <= 1000.0]
    ground_truth_rate: 100.0
    # Hz of wall time of /sim/status. [> 0.0, <= 100.0]
    status_rate: 10.0
    # s of wall time without a command before the lockstep bridge republishes the same joint state.
    # [in [0.001, 1.0]]
    lockstep_resend_timeout: 0.01
    # Lockstep commands must carry the header stamp of the joint state they answer; others are
    # dropped as stale (one step per state, even when a state was republished and answered twice).
    lockstep_require_stamp: false
    # s of wall time between the realtime bridge's log lines of the last interval's steps run, steps
    # late and steps on a stale command (0: none). [in [0.0, 3600.0]]
    report_period: 10.0
    # Hz of sim time of /clock (1000: every physics step). Every node on sim time takes each /clock
    # message through its executor (~0.4 ms each with these rclpy wheels), so a graph runs it lower.
    # [in [1.0, 1000.0]]
    clock_rate: 1000.0
    # How the 1 kHz thread waits for its next message: block (on a wait set; little CPU) or poll
    # (tries in a loop; answers at once, and keeps a core busy). [one of block, poll]
    take_wait: block
