# Parameter schema of the `clas_agent` node (clas/agent_node.py), in generate_parameter_library's
# format (see panda_common/parameters.py). The single source of the node's parameters: its --help,
# config/clas_agent.yaml and docs/parameters.md are generated from it.
clas_agent:
  agent:
    type: int
    default_value: 0
    description: >-
      Which agent of the export this node is: it loads that agent's π_i and decoder (and the shared π_c) and
      nothing else.
    validation:
      gt_eq<>: [0]
  policy_dir:
    type: string
    default_value: ""
    description: 'A clas.export directory (manifest.json and the part files); "" = clas/policies/dual_lift/clas_fixed_layer_seed0 (trained through the controllers and their safety layer).'
  arm_namespace:
    type: string
    default_value: ""
    description: >-
      Namespace of this agent's arm: it subscribes <ns>/joint_states and publishes <ns>/policy/action;
      "" = arm_<agent>.
  pot_pose_timeout:
    type: double
    default_value: 0.5
    description: >-
      s of wall time a policy step waits for the /pot/pose stamped at its joint state before it acts on the
      latest pose it has (and says so).
    validation:
      gt<>: [0.0]
