# Parameter schema of the `controller` node (controller_node/node.py), in generate_parameter_library's
# format (see panda_common/parameters.py). The single source of the node's parameters: its --help,
# config/controller.yaml and docs/parameters.md are generated from it.
controller:
  action_space:
    type: string
    default_value: JV
    description: >-
      The action space of thesis chapter 6 (JT JP JV CP CV and the OI_/MI_ delta spaces), or RMP
      (thesis chapter 7; its goal attractor's TCP goal comes on /goal). The policy must act in the same space.
    validation:
      one_of<>: [[JT, JP, JV, CP, CV, OI_JP, MI_JP, OI_JV, MI_JV, OI_CP, MI_CP, OI_CV, MI_CV, RMP]]
  arm_namespace:
    type: string
    default_value: ""
    description: >-
      Namespace of the arm this controller drives in a multi-arm graph (e.g. arm_0: /arm_0/joint_states,
      /arm_0/panda/torque_command, /arm_0/policy/action, /arm_0/controller/state); "" = the single-arm names.
  robot_model:
    type: string
    default_value: panda
    description: >-
      The arm: panda, or fr3 (its joint names fr3_joint1..7, the FR3's limits in the safety layer and
      the action bounds, its Pinocchio model in the Cartesian spaces' IK). RMP runs on the Panda only.
    validation:
      one_of<>: [[panda, fr3]]
  mode:
    type: string
    default_value: lockstep
    description: >-
      The sim bridge's mode (the same default): both tick once per joint state. lockstep: action ages in
      control ticks, with the policy barrier; realtime: action ages in wall time.
    validation:
      one_of<>: [[lockstep, realtime]]
  control_rate:
    type: double
    default_value: 1000.0
    description: Hz of the joint states the controller ticks on (the period of its integration and filters).
    validation:
      gt<>: [0.0]
  policy_rate:
    type: double
    default_value: 60.0
    description: Hz of the policy; the dt of the delta spaces and of JP's differentiation (<= control_rate).
    validation:
      gt<>: [0.0]
  stiffness:
    type: double_array
    default_value: [600.0, 600.0, 600.0, 600.0, 250.0, 150.0, 50.0]
    description: N m/rad, diagonal joint impedance stiffness, 7 values or one for all (libfranka's example).
    validation:
      lower_element_bounds<>: [0.0]
  damping:
    type: double_array
    default_value: [50.0, 50.0, 50.0, 50.0, 30.0, 25.0, 15.0]
    description: N m s/rad, diagonal joint impedance damping, 7 values or one for all (libfranka's example).
    validation:
      lower_element_bounds<>: [0.0]
  c:
    type: double_array
    default_value: [0.0]
    description: >-
      Delta-space constant, one value or one per action dimension, each > 0; [0.0] = the space's default
      (the bound of the derivative of the controlled variable).
  velocity_scale:
    type: double
    default_value: 0.5
    description: JV/CV joint velocity bound as a fraction of QD_MAX.
    validation:
      gt<>: [0.0]
      lt_eq<>: [1.0]
  workspace_low:
    type: double_array
    default_value: [0.2, -0.45, 0.02]
    description: m, lower corner of the CP target box (world frame), 3 values or one for all.
  workspace_high:
    type: double_array
    default_value: [0.8, 0.45, 0.7]
    description: m, upper corner of the CP target box (world frame); above workspace_low on every axis.
  max_linear_speed:
    type: double
    default_value: 0.5
    description: m/s, CV bound per axis and CP speed clip.
    validation:
      gt<>: [0.0]
  max_linear_acceleration:
    type: double
    default_value: 5.0
    description: m/s^2, default c of the CV delta spaces.
    validation:
      gt<>: [0.0]
  cartesian_gain:
    type: double
    default_value: 4.0
    description: 1/s, proportional gain of CP.
    validation:
      gt<>: [0.0]
  orientation_gain:
    type: double
    default_value: 4.0
    description: 1/s, gain of the IK's orientation hold.
    validation:
      gt_eq<>: [0.0]
  nullspace_gain:
    type: double
    default_value: 2.0
    description: 1/s, the IK's null-space pull towards Q_NEUTRAL.
    validation:
      gt_eq<>: [0.0]
  ik_damping:
    type: double
    default_value: 0.01
    description: Damping of the IK's least-squares pseudo-inverse.
    validation:
      gt_eq<>: [0.0]
  safety_layer:
    type: bool
    default_value: false
    description: "The deployment safety layer: low-pass filter, rate limiter, torque-rate limit (true on the robot)."
  rate_limiter:
    type: string
    default_value: ruckig
    description: "The safety layer's rate limiter: ruckig (online filter) or libfranka (limitRate)."
    validation:
      one_of<>: [[ruckig, libfranka]]
  lowpass_cutoff:
    type: double
    default_value: 5.0
    description: Hz, cutoff of the safety layer's target low-pass filter.
    validation:
      gt<>: [0.0]
  torque_rate_limit:
    type: bool
    default_value: true
    description: The 1000 N m/s torque-rate limit (with the safety layer).
  action_timeout:
    type: double
    default_value: 0.1
    description: s without a fresh action before the controller holds position.
    validation:
      gt<>: [0.0]
  joint_state_timeout:
    type: double
    default_value: 0.02
    description: s without a fresh joint state before the controller publishes no torque (the robot brakes).
    validation:
      gt<>: [0.0]
  state_publish_divider:
    type: int
    default_value: 100
    description: >-
      /controller/state is published every N ticks (1: every tick), besides the states at policy steps, on
      every change of holding, every tick without a joint state and the first one with joint states back.
    validation:
      gt_eq<>: [1]
  state_at_policy_steps:
    type: bool
    default_value: true
    description: >-
      Publish the state of the last tick of every policy period (the sim-time grid of the joint-state stamps):
      one per policy step, the state bags.metrics reads each step's ECV and NTE from.
  lockstep_policy_barrier:
    type: bool
    default_value: false
    description: "Lockstep: wait at each policy step for its action (controller_node.policy_barrier)."
  policy_barrier_timeout:
    type: double
    default_value: 0.5
    description: s of wall time the policy barrier waits for an action before going on without it.
    validation:
      gt<>: [0.0]
  policy_barrier_at_start:
    type: bool
    default_value: false
    description: The policy barrier is armed before the first action too (the first one lands on time).
  rmp_action_scale:
    type: double
    default_value: 0.5
    description: "RMP: rad of reactive joint displacement per unit action."
    validation:
      gt<>: [0.0]
  rmp_goal_gain:
    type: double
    default_value: 100.0
    description: "RMP: 1/s^2, stiffness of the goal attractor."
    validation:
      gt<>: [0.0]
  rmp_goal_damping:
    type: double
    default_value: 30.0
    description: "RMP: 1/s, damping of the goal attractor."
    validation:
      gt_eq<>: [0.0]
  rmp_reactive_gain:
    type: double
    default_value: 100.0
    description: "RMP: 1/s^2, stiffness of the reactive joint-space RMP."
    validation:
      gt<>: [0.0]
  rmp_reactive_damping:
    type: double
    default_value: 3.0
    description: "RMP: 1/s, damping of the reactive joint-space RMP."
    validation:
      gt_eq<>: [0.0]
  rmp_limit_damping:
    type: double
    default_value: 1.0
    description: "RMP: 1/s, damping of the joint-limit RMP."
    validation:
      gt_eq<>: [0.0]
  rmp_limit_sigma:
    type: double
    default_value: 0.5
    description: "RMP: rad/s, sigma of the joint-limit RMP."
    validation:
      gt<>: [0.0]
  rmp_limit_barrier:
    type: double
    default_value: 0.001
    description: "RMP: barrier of the joint-limit RMP; 0 = the thesis's zero potential."
    validation:
      gt_eq<>: [0.0]
  rmp_baseline:
    type: bool
    default_value: true
    description: "RMP: the goal attractor on (residual learning) or off (vanilla learning)."
  rmp_rate:
    type: double
    default_value: 120.0
    description: "RMP: Hz at which RMPflow is re-evaluated (its qdd held in between)."
    validation:
      gt<>: [0.0]
  take_wait:
    type: string
    default_value: block
    description: >-
      How the 1 kHz thread waits for its next message: block (on a wait set; little CPU) or poll (tries
      in a loop; answers at once, and keeps a core busy).
    validation:
      one_of<>: [[block, poll]]
