"""A minimal joint-state source stepping PandaSim, for the controller's tests and benchmark.

Not the sim bridge (that is sim_bridge's node): just enough robot to close
the loop over DDS. ``--mode realtime`` steps 1 ms per 1 kHz wall tick with
the latest torque (zero after 20 ms without one: a stand-in for the brakes);
``--mode lockstep`` steps once per torque command received. A std_msgs/Bool
on /joint_state_source/pause stops (true) and resumes (false) publishing.

    python -m controller_node.joint_state_source --mode realtime --profile gap
"""
from __future__ import annotations

import argparse
import sys
import time

import numpy as np

PAUSE_TOPIC = "/joint_state_source/pause"
COMMAND_TIMEOUT = 0.02  # s


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mode", choices=("realtime", "lockstep"), default="realtime")
    parser.add_argument("--task", default="reach")
    parser.add_argument("--profile", default="nominal", help="sim_bridge dynamics profile, or 'rotor'")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)

    import rclpy
    from rclpy.experimental import EventsExecutor
    from rclpy.node import Node
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Bool

    from msg_defs.msg import JointTorqueCommand
    from panda_common import panda_limits, topics
    from sim_bridge.profiles import GAP, DynamicsProfile
    from sim_bridge.simulation import PandaSim

    profile = DynamicsProfile(name="rotor", armature=GAP.armature) if args.profile == "rotor" else args.profile
    sim = PandaSim(args.task, seed=args.seed, profile=profile)
    rclpy.init()
    node = Node("joint_state_source")
    pub = node.create_publisher(JointState, topics.JOINT_STATES.name, topics.qos_for(topics.JOINT_STATES))
    msg = JointState()
    msg.name = list(panda_limits.JOINT_NAMES)
    state = {"tau": np.zeros(panda_limits.N_JOINTS), "tau_time": -1.0, "paused": False, "steps": 0}

    def publish() -> None:
        if state["paused"]:
            return
        msg.header.stamp = node.get_clock().now().to_msg()
        msg.position, msg.velocity = sim.q.tolist(), sim.qd.tolist()
        msg.effort = sim.tau_measured.tolist()
        pub.publish(msg)

    def on_torque(cmd: JointTorqueCommand) -> None:
        tau = np.asarray(cmd.effort, dtype=float)
        if tau.shape != (panda_limits.N_JOINTS,) or not np.all(np.isfinite(tau)):
            node.get_logger().error("torque command rejected: need 7 finite efforts")
            return
        state["tau"], state["tau_time"] = tau, time.monotonic()
        if args.mode == "lockstep":
            sim.step(tau)
            state["steps"] += 1
            publish()

    def on_pause(flag: Bool) -> None:
        state["paused"] = bool(flag.data)
        node.get_logger().info(f"paused={state['paused']}")

    def realtime_tick() -> None:
        fresh = time.monotonic() - state["tau_time"] <= COMMAND_TIMEOUT
        sim.step(state["tau"] if fresh else np.zeros(panda_limits.N_JOINTS))
        state["steps"] += 1
        publish()

    def lockstep_kick() -> None:
        # Re-send the state when no command came: starts (and restarts) the exchange.
        if time.monotonic() - state["tau_time"] > 0.05:
            publish()

    node.create_subscription(JointTorqueCommand, topics.TORQUE_COMMAND.name, on_torque,
                             topics.qos_for(topics.TORQUE_COMMAND))
    node.create_subscription(Bool, PAUSE_TOPIC, on_pause, 10)
    node.create_timer(1e-3, realtime_tick) if args.mode == "realtime" else node.create_timer(0.05, lockstep_kick)
    executor = EventsExecutor()
    executor.add_node(node)
    try:
        # EventsExecutor.spin() of this rclpy (7.1.5) runs timers once at most; spin_once works.
        while rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    except KeyboardInterrupt:
        pass
    except Exception as error:
        if type(error).__name__ != "ExternalShutdownException":
            raise
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
