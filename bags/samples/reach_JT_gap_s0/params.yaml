sim_bridge:
  ros__parameters:
    task: reach
    profile: gap
    seed: 0
    mode: lockstep
    camera_rate: 0.0
    image_width: 128
    image_height: 128
    watchdog_period: 0.02
    ground_truth_rate: 100.0
    status_rate: 10.0
    lockstep_resend_timeout: 0.01
    lockstep_require_stamp: false
controller:
  ros__parameters:
    action_space: JT
    mode: lockstep
    policy_rate: 60.0
    safety_layer: true
    action_timeout: 0.1
    joint_state_timeout: 0.1
    lockstep_policy_barrier: true
    policy_barrier_timeout: 0.5
    velocity_scale: 0.5
    use_sim_time: true
policy:
  ros__parameters:
    policy_path: /work/main/policy_node/policies/reach/JT/model.zip
    task: reach
    action_space: JT
    object_source: tracker
    rate_hz: 60.0
    joint_state_timeout: 0.1
    object_timeout: 0.25
    use_sim_time: true
bag_recorder:
  ros__parameters:
    storage: mcap
    flush_period: 1.0
    output: /work/main/bags/study/reach_JT_s0/bag
