# Generated from policy_node/parameters.yaml by `python -m panda_common.parameters --write`; do not edit.
# The defaults of policy: ros2 run panda_rl policy --ros-args --params-file policy_node/config/policy.yaml
policy:
  ros__parameters:
    # model.zip of a trained policy, with its policy.json (obstacle: its manifest.json) next to it;
    # "" = the shipped policy of task/action_space (obstacle: policy_node/obstacle/policies/RPL).
    policy_path: ""
    # reach | push | obstacle (a TD3 policy of obstacle_train, action_space RMP). [one of reach,
    # push, obstacle]
    task: reach
    # Must be the policy's; the controller must run the same space.
    action_space: JV
    # "" = the task's (reach | push); push_pose needs object_source ground_truth.
    observation_spec: ""
    # Where the box position comes from: tracker (/tracker/object_position) or ground_truth
    # (/sim/ground_truth/object_pose, debugging only). [one of tracker, ground_truth]
    object_source: tracker
    # The arm: panda, or fr3 (joints fr3_joint1..7, the FR3's limits and model in the observation;
    # the policy must be trained for it). "" policy_path then means
    # policy_node/policies/fr3/<task>/<space>. [one of panda, fr3]
    robot_model: panda
    # topic: the goal comes on /goal (sim_bridge's episode). sample (reach, a robot without a
    # scene): the node draws the goal of episode goal_seed from the task's goal distribution, as the
    # simulator does, uses it and publishes it on /goal once a second. [one of topic, sample]
    goal_source: topic
    # goal_source sample: the episode whose goal is drawn. [>= 0]
    goal_seed: 0
    # Hz of the actions (thesis - the policy acts at 60 Hz). [> 0.0, <= 1000.0]
    rate_hz: 60.0
    # Policy steps between a decision and the action published for it (a policy-level latency, the
    # rule of policy_eval --action-delay): the action of step k is the one decided at step k -
    # action_delay, the first decision standing in until then (again after the node was quiet or sim
    # time went back). 0 = act on each decision at once. [>= 0]
    action_delay: 0
    # s without /joint_states (1 kHz) before the node goes quiet. [> 0.0]
    joint_state_timeout: 0.1
    # s without a box position (the tracker's 30 Hz) before the node goes quiet. [> 0.0]
    object_timeout: 0.25
    # obstacle: s without a beta-VAE latent (the camera's 30 Hz) before the node goes quiet.
    latent_timeout: 0.25
    # s; 0 = a goal (published once per episode) never goes stale. [>= 0.0]
    goal_timeout: 0.0
    # On sim time, obstacle or push with object_source tracker: the camera's rate (Hz, the graph
    # sets it); > 0 waits at each step that takes a frame for that frame's latent (obstacle, as
    # training does) or tracked box (push) (policy_node.obstacle.frame_sync); 0 = act on the latest.
    # [>= 0.0]
    camera_rate: 0.0
    # s of wall time a wait for a frame's latent or tracked box lasts at most.
    latent_wait_timeout: 0.2
