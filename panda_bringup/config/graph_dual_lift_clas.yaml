# The decentralised CLAS lifting graph (./run.sh graph --profile dual_lift_clas): one bridge hosting both
# arms, per arm a JV controller and a CLAS agent under /arm_<i>; lockstep sim time. The launcher sets each
# controller's and agent's arm_namespace (arm_<i>) and agent index, the controllers' JV/20 Hz/safety-layer
# settings the policy needs, use_sim_time on the controllers and, with --seed, the episode's seed.
lift_bridge:
  ros__parameters:
    scene: dual-arm-lift
    seed: 0
    watchdog_period: 0.020
    pot_pose_rate: 100.0      # Hz of sim time; the agents act at 20 Hz on the pose stamped with their state
    ground_truth_rate: 100.0
    clock_rate: 100.0         # /clock every 10 ms of sim time: each sim-time node pays ~0.4 ms per message
    lockstep_resend_timeout: 0.010
controller_0: &controller
  ros__parameters:
    action_timeout: 0.1
    joint_state_timeout: 1.0   # s of wall time: sim time stands still while a loaded host stalls a node; a
                               # resync after a 0.1 s stall (the reach profile's) changes the episode
    policy_barrier_timeout: 5.0    # s of wall time; then on without it (a dead agent). Not the reach profile's
                                   # 0.5 s: on a loaded host an agent's first decision took longer, and a step
                                   # that goes on without its action makes the episode another one
    policy_barrier_at_start: true  # until the agent is up, one policy step per timeout
controller_1: *controller
clas_agent_0: &agent
  ros__parameters:
    policy_dir: ""            # "" = clas/policies/dual_lift/clas_fixed_layer_seed0
    pot_pose_timeout: 0.5
clas_agent_1: *agent
