# Generated from sim_bridge/lift_bridge_parameters.yaml by `python -m panda_common.parameters --write`; do not edit.
# The defaults of lift_bridge: ros2 run panda_rl lift_bridge --ros-args --params-file sim_bridge/config/lift_bridge.yaml
lift_bridge:
  ros__parameters:
    # The lifting scene of sim_bridge/lift_scene.py (the CLAS training scene), its arms torque-
    # driven at 1 kHz; arm i's topics are the single-arm ones under /arm_<i>. [one of "dual-arm-
    # lift", "four-arm-lift"]
    scene: "dual-arm-lift"
    # Seed of the first episode (the initial state clas.envs' reset(seed=...) gives). [>= 0]
    seed: 0
    # s of sim time without a valid command before an arm is braked. [>= 0.002]
    watchdog_period: 0.02
    # N m s/rad per joint of the brake the watchdog applies (every arm). [each >= 0.0, 7 values]
    brake_damping: [40.0, 40.0, 40.0, 40.0, 5.0, 5.0, 3.0]
    # Hz of sim time of /pot/pose, the agents' o_c; each agent waits at its policy step for the pose
    # stamped there, so a multiple of the policy rate (20 Hz). [in [1.0, 1000.0]]
    pot_pose_rate: 100.0
    # Hz of sim time of /sim/ground_truth/pot_pose (evaluation only). [in [1.0, 1000.0]]
    ground_truth_rate: 100.0
    # Hz of sim time of /clock (each sim-time node pays ~0.4 ms per message). [in [1.0, 1000.0]]
    clock_rate: 100.0
    # s of wall time without every arm's command before the bridge republishes the same joint states
    # (a lost state or command must not stall lockstep). [in [0.001, 1.0]]
    lockstep_resend_timeout: 0.01
    # How the physics thread waits for commands: block (on a wait set) or poll (a busy core). [one
    # of block, poll]
    take_wait: block
