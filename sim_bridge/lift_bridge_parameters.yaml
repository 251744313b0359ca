# Parameter schema of the `lift_bridge` node (sim_bridge/lift_node.py), in generate_parameter_library's
# format (see panda_common/parameters.py). The single source of the node's parameters: its --help,
# config/lift_bridge.yaml and docs/parameters.md are generated from it.
lift_bridge:
  scene:
    type: string
    default_value: dual-arm-lift
    description: >-
      The lifting scene of sim_bridge/lift_scene.py (the CLAS training scene), its arms torque-driven at 1 kHz;
      arm i's topics are the single-arm ones under /arm_<i>.
    validation:
      one_of<>: [[dual-arm-lift, four-arm-lift]]
  seed:
    type: int
    default_value: 0
    description: Seed of the first episode (the initial state clas.envs' reset(seed=...) gives).
    validation:
      gt_eq<>: [0]
  watchdog_period:
    type: double
    default_value: 0.02
    description: s of sim time without a valid command before an arm is braked.
    validation:
      gt_eq<>: [0.002]
  brake_damping:
    type: double_array
    default_value: [40.0, 40.0, 40.0, 40.0, 5.0, 5.0, 3.0]
    description: N m s/rad per joint of the brake the watchdog applies (every arm).
    validation:
      fixed_size<>: [7]
      lower_element_bounds<>: [0.0]
  pot_pose_rate:
    type: double
    default_value: 100.0
    description: >-
      Hz of sim time of /pot/pose, the agents' o_c; each agent waits at its policy step for the pose stamped
      there, so a multiple of the policy rate (20 Hz).
    validation:
      bounds<>: [1.0, 1000.0]
  ground_truth_rate:
    type: double
    default_value: 100.0
    description: Hz of sim time of /sim/ground_truth/pot_pose (evaluation only).
    validation:
      bounds<>: [1.0, 1000.0]
  clock_rate:
    type: double
    default_value: 100.0
    description: Hz of sim time of /clock (each sim-time node pays ~0.4 ms per message).
    validation:
      bounds<>: [1.0, 1000.0]
  lockstep_resend_timeout:
    type: double
    default_value: 0.01
    description: >-
      s of wall time without every arm's command before the bridge republishes the same joint states (a lost
      state or command must not stall lockstep).
    validation:
      bounds<>: [0.001, 1.0]
  take_wait:
    type: string
    default_value: block
    description: "How the physics thread waits for commands: block (on a wait set) or poll (a busy core)."
    validation:
      one_of<>: [[block, poll]]
