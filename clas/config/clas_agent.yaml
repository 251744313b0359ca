# Generated from clas/agent_parameters.yaml by `python -m panda_common.parameters --write`; do not edit.
# The defaults of clas_agent: ros2 run panda_rl clas_agent --ros-args --params-file clas/config/clas_agent.yaml
clas_agent:
  ros__parameters:
    # Which agent of the export this node is: it loads that agent's π_i and decoder (and the shared
    # π_c) and nothing else. [>= 0]
    agent: 0
    # A clas.export directory (manifest.json and the part files); "" =
    # clas/policies/dual_lift/clas_fixed_layer_seed0 (trained through the controllers and their
    # safety layer).
    policy_dir: ""
    # Namespace of this agent's arm: it subscribes <ns>/joint_states and publishes
    # <ns>/policy/action; "" = arm_<agent>.
    arm_namespace: ""
    # s of wall time a policy step waits for the /pot/pose stamped at its joint state before it acts
    # on the latest pose it has (and says so). [> 0.0]
    pot_pose_timeout: 0.5
