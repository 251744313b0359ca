# Generated from controller_node/parameters.yaml by `python -m panda_common.parameters --write`; do not edit.
# The defaults of controller: ros2 run panda_rl controller --ros-args --params-file controller_node/config/controller.yaml
controller:
  ros__parameters:
    # The action space of thesis chapter 6 (JT JP JV CP CV and the OI_/MI_ delta spaces), or RMP
    # (thesis chapter 7; its goal attractor's TCP goal comes on /goal). The policy must act in the
    # same space. [one of JT, JP, JV, CP, CV, OI_JP, MI_JP, OI_JV, MI_JV, OI_CP, MI_CP, OI_CV,
    # MI_CV, RMP]
    action_space: JV
    # Namespace of the arm this controller drives in a multi-arm graph (e.g. arm_0:
    # /arm_0/joint_states, /arm_0/panda/torque_command, /arm_0/policy/action,
    # /arm_0/controller/state); "" = the single-arm names.
    arm_namespace: ""
    # The arm: panda, or fr3 (its joint names fr3_joint1..7, the FR3's limits in the safety layer
    # and the action bounds, its Pinocchio model in the Cartesian spaces' IK). RMP runs on the Panda
    # only. [one of panda, fr3]
    robot_model: panda
    # The sim bridge's mode (the same default): both tick once per joint state. lockstep: action
    # ages in control ticks, with the policy barrier; realtime: action ages in wall time. [one of
    # lockstep, realtime]
    mode: lockstep
    # Hz of the joint states the controller ticks on (the period of its integration and filters). [>
    # 0.0]
    control_rate: 1000.0
    # Hz of the policy; the dt of the delta spaces and of JP's differentiation (<= control_rate). [>
    # 0.0]
    policy_rate: 60.0
    # N m/rad, diagonal joint impedance stiffness, 7 values or one for all (libfranka's example).
    # [each >= 0.0]
    stiffness: [600.0, 600.0, 600.0, 600.0, 250.0, 150.0, 50.0]
    # N m s/rad, diagonal joint impedance damping, 7 values or one for all (libfranka's example).
    # [each >= 0.0]
    damping: [50.0, 50.0, 50.0, 50.0, 30.0, 25.0, 15.0]
    # Delta-space constant, one value or one per action dimension, each > 0; [0.0] = the space's
    # default (the bound of the derivative of the controlled variable).
    c: [0.0]
    # JV/CV joint velocity bound as a fraction of QD_MAX. [> 0.0, <= 1.0]
    velocity_scale: 0.5
    # m, lower corner of the CP target box (world frame), 3 values or one for all.
    workspace_low: [0.2, -0.45, 0.02]
    # m, upper corner of the CP target box (world frame); above workspace_low on every axis.
    workspace_high: [0.8, 0.45, 0.7]
    # m/s, CV bound per axis and CP speed clip. [> 0.0]
    max_linear_speed: 0.5
    # m/s^2, default c of the CV delta spaces. [> 0.0]
    max_linear_acceleration: 5.0
    # 1/s, proportional gain of CP. [> 0.0]
    cartesian_gain: 4.0
    # 1/s, gain of the IK's orientation hold. [>= 0.0]
    orientation_gain: 4.0
    # 1/s, the IK's null-space pull towards Q_NEUTRAL. [>= 0.0]
    nullspace_gain: 2.0
    # Damping of the IK's least-squares pseudo-inverse. [>= 0.0]
    ik_damping: 0.01
    # The deployment safety layer: low-pass filter, rate limiter, torque-rate limit (true on the
    # robot).
    safety_layer: false
    # The safety layer's rate limiter: ruckig (online filter) or libfranka (limitRate). [one of
    # ruckig, libfranka]
    rate_limiter: ruckig
    # Hz, cutoff of the safety layer's target low-pass filter. [> 0.0]
    lowpass_cutoff: 5.0
    # The 1000 N m/s torque-rate limit (with the safety layer).
    torque_rate_limit: true
    # s without a fresh action before the controller holds position. [> 0.0]
    action_timeout: 0.1
    # s without a fresh joint state before the controller publishes no torque (the robot brakes). [>
    # 0.0]
    joint_state_timeout: 0.02
    # /controller/state is published every N ticks (1: every tick), besides the states at policy
    # steps, on every change of holding, every tick without a joint state and the first one with
    # joint states back. [>= 1]
    state_publish_divider: 100
    # Publish the state of the last tick of every policy period (the sim-time grid of the joint-
    # state stamps): one per policy step, the state bags.metrics reads each step's ECV and NTE from.
    state_at_policy_steps: true
    # Lockstep: wait at each policy step for its action (controller_node.policy_barrier).
    lockstep_policy_barrier: false
    # s of wall time the policy barrier waits for an action before going on without it. [> 0.0]
    policy_barrier_timeout: 0.5
    # The policy barrier is armed before the first action too (the first one lands on time).
    policy_barrier_at_start: false
    # RMP: rad of reactive joint displacement per unit action. [> 0.0]
    rmp_action_scale: 0.5
    # RMP: 1/s^2, stiffness of the goal attractor. [> 0.0]
    rmp_goal_gain: 100.0
    # RMP: 1/s, damping of the goal attractor. [>= 0.0]
    rmp_goal_damping: 30.0
    # RMP: 1/s^2, stiffness of the reactive joint-space RMP. [> 0.0]
    rmp_reactive_gain: 100.0
    # RMP: 1/s, damping of the reactive joint-space RMP. [>= 0.0]
    rmp_reactive_damping: 3.0
    # RMP: 1/s, damping of the joint-limit RMP. [>= 0.0]
    rmp_limit_damping: 1.0
    # RMP: rad/s, sigma of the joint-limit RMP. [> 0.0]
    rmp_limit_sigma: 0.5
    # RMP: barrier of the joint-limit RMP; 0 = the thesis's zero potential. [>= 0.0]
    rmp_limit_barrier: 0.001
    # RMP: the goal attractor on (residual learning) or off (vanilla learning).
    rmp_baseline: true
    # RMP: Hz at which RMPflow is re-evaluated (its qdd held in between). [> 0.0]
    rmp_rate: 120.0
    # How the 1 kHz thread waits for its next message: block (on a wait set; little CPU) or poll
    # (tries in a loop; answers at once, and keeps a core busy). [one of block, poll]
    take_wait: block
