# Parameter schema of the `sim_bridge` node (sim_bridge/node.py), in generate_parameter_library's
# format (see panda_common/parameters.py). The single source of the node's parameters: its --help,
# config/sim_bridge.yaml and docs/parameters.md are generated from it.
sim_bridge:
  task:
    type: string
    default_value: reach
    description: The scene and episodes of the first reset (a /sim/reset may switch it).
    validation:
      one_of<>: [[reach, push, obstacle]]
  profile:
    type: string
    default_value: nominal
    description: "Robot profile: nominal (the training simulator), gap (the stand-in for the real robot) or gap_harsh (a worse real robot: twice the identified friction, a 1 kg payload, quantised encoders; sim_bridge/profiles.py)."
    validation:
      one_of<>: [[nominal, gap, gap_harsh]]
  robot_model:
    type: string
    default_value: panda
    description: >-
      The simulated arm: panda, or fr3 (panda_common/fr3_model.py; joints fr3_joint1..7; the reach scene
      only: push and obstacle refuse it).
    validation:
      one_of<>: [[panda, fr3]]
  seed:
    type: int
    default_value: 0
    description: Seed of the first episode.
    validation:
      gt_eq<>: [0]
  n_obstacles:
    type: int
    default_value: 1
    description: Obstacles of the obstacle task.
    validation:
      bounds<>: [1, 3]
  obstacle_layout:
    type: string
    default_value: centred
    description: >-
      Where the obstacle task's first obstacle sits (sim_bridge/obstacles.py): on the straight start-goal
      segment (centred), beside it to a random side (offset), or beside it and twice the size (offset_large).
    validation:
      one_of<>: [[centred, offset, offset_large]]
  obstacle_shapes:
    type: string_array
    default_value: [cuboid, sphere, cylinder]
    description: >-
      The obstacle kinds the obstacle task draws from (sim_bridge/obstacles.py); a subset replays chapter 7's
      unseen-shape test (a policy trained on two kinds, shown the third).
    validation:
      not_empty<>: []
      one_of<>: [[cuboid, sphere, cylinder]]
  mode:
    type: string
    default_value: lockstep
    description: "lockstep: one 1 ms physics step per torque command; realtime: a wall-clock paced 1 kHz loop."
    validation:
      one_of<>: [[lockstep, realtime]]
  camera_rate:
    type: double
    default_value: 30.0
    description: Hz of simulated time of /camera/image_raw; 0 turns the camera off.
    validation:
      bounds<>: [0.0, 1000.0]
  image_width:
    type: int
    default_value: 128
    description: px of the camera image (the scenes' offscreen buffer is 640 x 480).
    validation:
      bounds<>: [16, 640]
  image_height:
    type: int
    default_value: 128
    description: px of the camera image.
    validation:
      bounds<>: [16, 480]
  watchdog_period:
    type: double
    default_value: 0.02
    description: s without a valid command before the arm is braked.
    validation:
      gt_eq<>: [0.002]
  brake_damping:
    type: double_array
    default_value: [40.0, 40.0, 40.0, 40.0, 5.0, 5.0, 3.0]
    description: N m s/rad per joint of the brake the watchdog applies.
    validation:
      fixed_size<>: [7]
      lower_element_bounds<>: [0.0]
  ground_truth_rate:
    type: double
    default_value: 100.0
    description: Hz of simulated time of /sim/ground_truth/* (evaluation only).
    validation:
      gt<>: [0.0]
      lt_eq<>: [1000.0]
  status_rate:
    type: double
    default_value: 10.0
    description: Hz of wall time of /sim/status.
    validation:
      gt<>: [0.0]
      lt_eq<>: [100.0]
  lockstep_resend_timeout:
    type: double
    default_value: 0.01
    description: s of wall time without a command before the lockstep bridge republishes the same joint state.
    validation:
      bounds<>: [0.001, 1.0]
  lockstep_require_stamp:
    type: bool
    default_value: false
    description: >-
      Lockstep commands must carry the header stamp of the joint state they answer; others are dropped as
      stale (one step per state, even when a state was republished and answered twice).
  report_period:
    type: double
    default_value: 10.0
    description: >-
      s of wall time between the realtime bridge's log lines of the last interval's steps run, steps late
      and steps on a stale command (0: none).
    validation:
      bounds<>: [0.0, 3600.0]
  clock_rate:
    type: double
    default_value: 1000.0
    description: >-
      Hz of sim time of /clock (1000: every physics step). Every node on sim time takes each /clock message
      through its executor (~0.4 ms each with these rclpy wheels), so a graph runs it lower.
    validation:
      bounds<>: [1.0, 1000.0]
  take_wait:
    type: string
    default_value: block
    description: >-
      How the 1 kHz thread waits for its next message: block (on a wait set; little CPU) or poll (tries
      in a loop; answers at once, and keeps a core busy).
    validation:
      one_of<>: [[block, poll]]
