# Parameter schema of the `policy` node (policy_node/node.py), in generate_parameter_library's
# format (see panda_common/parameters.py). The single source of the node's parameters: its --help,
# config/policy.yaml and docs/parameters.md are generated from it.
policy:
  policy_path:
    type: string
    default_value: ""
    description: >-
      model.zip of a trained policy, with its policy.json (obstacle: its manifest.json) next to it;
      "" = the shipped policy of task/action_space (obstacle: policy_node/obstacle/policies/RPL).
  task:
    type: string
    default_value: reach
    description: "reach | push | obstacle (a TD3 policy of obstacle_train, action_space RMP)."
    validation:
      one_of<>: [[reach, push, obstacle]]
  action_space:
    type: string
    default_value: JV
    description: Must be the policy's; the controller must run the same space.
  observation_spec:
    type: string
    default_value: ""
    description: '"" = the task''s (reach | push); push_pose needs object_source ground_truth.'
  object_source:
    type: string
    default_value: tracker
    description: "Where the box position comes from: tracker (/tracker/object_position) or ground_truth (/sim/ground_truth/object_pose, debugging only)."
    validation:
      one_of<>: [[tracker, ground_truth]]
  robot_model:
    type: string
    default_value: panda
    description: >-
      The arm: panda, or fr3 (joints fr3_joint1..7, the FR3's limits and model in the observation; the
      policy must be trained for it). "" policy_path then means policy_node/policies/fr3/<task>/<space>.
    validation:
      one_of<>: [[panda, fr3]]
  goal_source:
    type: string
    default_value: topic
    description: >-
      topic: the goal comes on /goal (sim_bridge's episode). sample (reach, a robot without a scene):
      the node draws the goal of episode goal_seed from the task's goal distribution, as the simulator
      does, uses it and publishes it on /goal once a second.
    validation:
      one_of<>: [[topic, sample]]
  goal_seed:
    type: int
    default_value: 0
    description: "goal_source sample: the episode whose goal is drawn."
    validation:
      gt_eq<>: [0]
  rate_hz:
    type: double
    default_value: 60.0
    description: Hz of the actions (thesis - the policy acts at 60 Hz).
    validation:
      gt<>: [0.0]
      lt_eq<>: [1000.0]
  action_delay:
    type: int
    default_value: 0
    description: >-
      Policy steps between a decision and the action published for it (a policy-level latency, the rule of
      policy_eval --action-delay): the action of step k is the one decided at step k - action_delay, the
      first decision standing in until then (again after the node was quiet or sim time went back). 0 = act
      on each decision at once.
    validation:
      gt_eq<>: [0]
  joint_state_timeout:
    type: double
    default_value: 0.1
    description: s without /joint_states (1 kHz) before the node goes quiet.
    validation:
      gt<>: [0.0]
  object_timeout:
    type: double
    default_value: 0.25
    description: s without a box position (the tracker's 30 Hz) before the node goes quiet.
    validation:
      gt<>: [0.0]
  latent_timeout:
    type: double
    default_value: 0.25
    description: "obstacle: s without a beta-VAE latent (the camera's 30 Hz) before the node goes quiet."
  goal_timeout:
    type: double
    default_value: 0.0
    description: s; 0 = a goal (published once per episode) never goes stale.
    validation:
      gt_eq<>: [0.0]
  camera_rate:
    type: double
    default_value: 0.0
    description: >-
      On sim time, obstacle or push with object_source tracker: the camera's rate (Hz, the graph sets it); > 0
      waits at each step that takes a frame for that frame's latent (obstacle, as training does) or tracked box
      (push) (policy_node.obstacle.frame_sync); 0 = act on the latest.
    validation:
      gt_eq<>: [0.0]
  latent_wait_timeout:
    type: double
    default_value: 0.2
    description: s of wall time a wait for a frame's latent or tracked box lasts at most.
