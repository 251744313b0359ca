# policy: trained network -> /policy/action at 60 Hz (see policy_node/node.py --help).
policy:
  ros__parameters:
    # model.zip with its policy.json (obstacle: its manifest.json); "" = the shipped one,
    # policy_node/policies/<task>/<action_space>/model.zip (obstacle: policy_node/obstacle/policies/RPL).
    policy_path: ""
    task: reach            # reach | push | obstacle (action_space RMP)
    action_space: JV       # must be the policy's; the controller must run the same space
    observation_spec: ""   # "" = the task's (reach | push); push_pose needs object_source ground_truth
    object_source: tracker # tracker (/tracker/object_position) | ground_truth (/sim/ground_truth/object_pose, debugging)
    rate_hz: 60.0          # thesis: the policy acts at 60 Hz
    joint_state_timeout: 0.1  # s; /joint_states arrive at 1 kHz
    object_timeout: 0.25      # s; the tracker publishes at 30 Hz
    latent_timeout: 0.25      # s; obstacle: the beta-VAE latent comes at the camera's 30 Hz
    goal_timeout: 0.0         # s; 0 = a goal (published once per episode) never goes stale
    camera_rate: 0.0          # Hz; obstacle on sim time: > 0 waits for each frame's latent (the graph sets it)
    latent_wait_timeout: 0.2  # s of wall time such a wait lasts at most
