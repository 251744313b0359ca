# Parameters of the `controller` node (controller_node/node.py), with their defaults.
# ./run.sh controller --ros-args --params-file controller_node/config/controller.yaml -p action_space:=CV
controller:
  ros__parameters:
    action_space: JV            # JT JP JV CP CV OI_JP MI_JP OI_JV MI_JV OI_CP MI_CP OI_CV MI_CV, or RMP
    mode: realtime              # realtime: 1 kHz wall timer; lockstep: one tick per joint state
    control_rate: 1000.0        # Hz
    policy_rate: 60.0           # Hz; dt of the delta spaces and of JP's differentiation
    stiffness: [600.0, 600.0, 600.0, 600.0, 250.0, 150.0, 50.0]   # N m/rad (libfranka example)
    damping: [50.0, 50.0, 50.0, 50.0, 30.0, 25.0, 15.0]           # N m s/rad
    c: [0.0]                    # delta constant; [0.0] = default (bound of the derivative of v)
    velocity_scale: 0.5         # JV/CV joint velocity bound = velocity_scale * QD_MAX
    workspace_low: [0.20, -0.45, 0.02]   # m, CP target box (world frame)
    workspace_high: [0.80, 0.45, 0.70]
    max_linear_speed: 0.5       # m/s, CV bound per axis and CP speed clip
    max_linear_acceleration: 5.0  # m/s^2, default c of the CV delta spaces
    cartesian_gain: 4.0         # 1/s, CP proportional law
    orientation_gain: 4.0       # 1/s, IK orientation hold
    nullspace_gain: 2.0         # 1/s, IK pull towards Q_NEUTRAL
    ik_damping: 0.01
    safety_layer: false         # true on the robot: low-pass, rate limiter, torque-rate limit
    rate_limiter: ruckig        # ruckig | libfranka
    lowpass_cutoff: 5.0         # Hz
    torque_rate_limit: true     # 1000 N m/s, with the safety layer
    action_timeout: 0.1         # s without a good action: hold position
    joint_state_timeout: 0.02   # s without a joint state: no torque
    state_publish_divider: 1    # /controller/state every N ticks
    # RMP space only (thesis chapter 7; the attractor's TCP goal comes on /goal):
    rmp_action_scale: 0.5       # rad of reactive joint displacement per unit action
    rmp_goal_gain: 100.0        # 1/s^2, goal attractor f = gain (-d) - damping d_dot
    rmp_goal_damping: 30.0      # 1/s
    rmp_reactive_gain: 100.0    # 1/s^2, reactive joint-space RMP (the goal attractor's stiffness)
    rmp_reactive_damping: 3.0   # 1/s
    rmp_limit_damping: 1.0      # 1/s, joint-limit RMP
    rmp_limit_sigma: 0.5        # rad/s
    rmp_limit_barrier: 0.001    # 0 = the thesis's zero potential
    rmp_baseline: true          # goal attractor on (residual learning) | off (vanilla learning)
    rmp_rate: 120.0             # Hz, RMPflow re-evaluated at this rate, qdd held in between
