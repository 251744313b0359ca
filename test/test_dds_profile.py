"""The nodes' and the recorder's Fast DDS profiles (applied unless the user chose one or another RMW, loadable, and
together keeping every message of a recorder starved for seconds), UDP alone for a node that replaces a killed one,
and the removal of what killed processes left in /dev/shm."""
from __future__ import annotations

import os
import subprocess
import sys

import pytest

from panda_common.dds import restarted_after_kill_transports, use_transports
from ros_processes import REPORT_PROGRESS


@pytest.mark.unit
def test_the_profile_is_set_only_where_nothing_else_was_chosen():
    for role in ("node", "recorder"):
        env: dict = {}
        path = use_transports(role, env)
        assert path and env["FASTRTPS_DEFAULT_PROFILES_FILE"] == path and path.endswith(f"fastdds_{role}.xml")
        mine = {"FASTDDS_DEFAULT_PROFILES_FILE": "/etc/my_profile.xml"}
        assert use_transports(role, mine) is None and "FASTRTPS_DEFAULT_PROFILES_FILE" not in mine
        other = {"RMW_IMPLEMENTATION": "rmw_cyclonedds_cpp"}
        assert use_transports(role, other) is None and "FASTRTPS_DEFAULT_PROFILES_FILE" not in other
    with pytest.raises(ValueError, match="unknown transport role"):
        use_transports("sensor", {})


@pytest.mark.unit
def test_a_node_replacing_a_killed_one_gets_udp_only_unless_something_else_was_chosen():
    env: dict = {}
    assert restarted_after_kill_transports(env) and env == {"FASTDDS_BUILTIN_TRANSPORTS": "UDPv4"}
    # Then neither shared-memory profile is applied over it.
    for role in ("node", "recorder"):
        assert use_transports(role, env) is None and "FASTRTPS_DEFAULT_PROFILES_FILE" not in env
    for chosen in ({"FASTDDS_BUILTIN_TRANSPORTS": "SHM"}, {"FASTRTPS_DEFAULT_PROFILES_FILE": "/etc/p.xml"},
                   {"RMW_IMPLEMENTATION": "rmw_cyclonedds_cpp"}):
        env = dict(chosen)
        assert not restarted_after_kill_transports(env) and env == chosen


@pytest.mark.component
def test_fast_dds_loads_it():
    """A participant made with a profile has the profile's shared-memory segment (the recorder's 4 MiB, a
    node's 16 MiB, against Fast DDS's default of 512 KiB; the segment is a file in /dev/shm named by the
    participant's GUID), and Fast DDS prints no XML error."""
    code = """
import os, sys, rclpy
from rclpy.node import Node
from panda_common.dds import use_transports
if sys.argv[1] != "default":
    use_transports(sys.argv[1])
before = set(os.listdir("/dev/shm"))
rclpy.init()
node = Node("dds_profile_probe")
from std_msgs.msg import String
pub = node.create_publisher(String, "dds_profile_probe", 10)
pub.publish(String(data="x"))
new = [f for f in set(os.listdir("/dev/shm")) - before if f.startswith("fastrtps_") and "port" not in f]
print(max((os.path.getsize("/dev/shm/" + f) for f in new), default=0))
"""
    sizes = {}
    for kind, domain in (("default", "93"), ("recorder", "94"), ("node", "95")):
        env = {k: v for k, v in os.environ.items() if "PROFILES_FILE" not in k}
        env["ROS_DOMAIN_ID"] = domain
        out = subprocess.run([sys.executable, "-c", code, kind], capture_output=True, text=True, timeout=60, env=env)
        assert out.returncode == 0 and "XMLPARSER" not in out.stderr + out.stdout, out.stderr
        sizes[kind] = int(out.stdout.strip().splitlines()[-1])
    assert 0 < sizes["default"] < 1 << 20 and sizes["recorder"] >= 4 << 20 and sizes["node"] >= 16 << 20, sizes


@pytest.mark.component
def test_stale_shared_memory_of_a_killed_process_is_removed_and_a_live_ones_kept():
    """A SIGKILLed participant's Fast DDS files go; a live participant's stay and it still talks."""
    import signal
    import time

    from panda_common.dds import SHM_DIR, clean_stale_shm

    env = {**os.environ, "ROS_DOMAIN_ID": "96"}
    start = set(os.listdir(SHM_DIR))
    hold = "import rclpy, time; from rclpy.node import Node; rclpy.init(); n = Node('{}'); print('up', flush=True); time.sleep(120)"
    victim = subprocess.Popen([sys.executable, "-c", hold.format("victim")], env=env, stdout=subprocess.PIPE, text=True)
    live = subprocess.Popen([sys.executable, "-c", hold.format("live")], env=env, stdout=subprocess.PIPE, text=True)
    try:
        assert victim.stdout.readline().strip() == "up" and live.stdout.readline().strip() == "up"
        time.sleep(1.0)
        created = {f for f in set(os.listdir(SHM_DIR)) - start if f.startswith("fastrtps_")}
        assert created, "the participants made no shared-memory files"
        victim.send_signal(signal.SIGKILL)
        victim.wait(timeout=10)
        assert clean_stale_shm() > 0
        left = {f for f in os.listdir(SHM_DIR) if f in created}
        assert left and left < created  # the live participant's files stay, the killed one's go
        assert live.poll() is None
    finally:
        for proc in (victim, live):
            if proc.poll() is None:
                proc.kill()
                proc.wait(timeout=10)


# A subscriber and a publisher with Fast DDS's defaults; the publisher is SIGKILLed, the subscriber exits cleanly.
SUBSCRIBER = """
import rclpy, time
from rclpy.node import Node
from std_msgs.msg import String
rclpy.init()
node = Node("stale_subscriber")
node.create_subscription(String, "stale", lambda msg: print("got", flush=True), 10)
print("up", flush=True)
end = time.monotonic() + 60
while time.monotonic() < end and not __import__("os").path.exists(__import__("sys").argv[1]):
    rclpy.spin_once(node, timeout_sec=0.05)
node.destroy_node()
rclpy.shutdown()
"""
PUBLISHER = """
import rclpy, time
from rclpy.node import Node
from std_msgs.msg import String
rclpy.init()
node = Node("stale_publisher")
pub = node.create_publisher(String, "stale", 10)
while True:
    pub.publish(String(data="x"))
    time.sleep(0.01)
"""


def port_number(name: str) -> int | None:
    """N of a shared-memory port file ``fastrtps_port<N>`` (None for any other file, its lock files included)."""
    tail = name[len("fastrtps_port"):]
    return int(tail) if name.startswith("fastrtps_port") and tail.isdigit() else None


def in_domain(port: int, domain: int) -> bool:
    """Whether a port number belongs to ROS domain ``domain`` (RTPS: 7400 + 250 d up to the next domain's)."""
    return 7400 + 250 * domain <= port < 7650 + 250 * domain


def leave_stale_ports(domain: int, tmp_path) -> dict[str, tuple[int, int]]:
    """The shared-memory port files a SIGKILLed writer leaves in ``domain`` once its reader has exited
    cleanly (the reader removes its lock file; the port's reference count, held in the port, stays
    above zero): name -> (inode, size)."""
    import signal

    env = {k: v for k, v in os.environ.items() if "PROFILES_FILE" not in k and k != "FASTDDS_BUILTIN_TRANSPORTS"}
    env["ROS_DOMAIN_ID"] = str(domain)
    before = set(os.listdir("/dev/shm"))
    done = tmp_path / "stale_done"
    sub = subprocess.Popen([sys.executable, "-c", SUBSCRIBER, str(done)], env=env, stdout=subprocess.PIPE, text=True)
    pub = None
    try:
        assert sub.stdout.readline().strip() == "up"
        pub = subprocess.Popen([sys.executable, "-c", PUBLISHER], env=env, stdout=subprocess.DEVNULL)
        assert sub.stdout.readline().strip() == "got", "the stale pair never talked"
        pub.send_signal(signal.SIGKILL)
        pub.wait(timeout=10)
        done.touch()
        assert sub.wait(timeout=30) == 0
    finally:
        for proc in (sub, pub):
            if proc is not None and proc.poll() is None:
                proc.kill()
                proc.wait(timeout=10)
    ports = {}
    for name in set(os.listdir("/dev/shm")) - before:
        if port_number(name) is not None:
            info = os.stat(f"/dev/shm/{name}")
            ports[name] = (info.st_ino, info.st_size)
    return ports


def own_ports(pid: int) -> dict[str, int]:
    """The shared-memory ports process ``pid`` reads (it holds their ``_el``/``_sl`` lock file open): name -> inode."""
    ports = {}
    for fd in os.listdir(f"/proc/{pid}/fd"):
        try:
            target = os.readlink(f"/proc/{pid}/fd/{fd}")
        except OSError:
            continue
        name = os.path.basename(target)[:-3]
        if target.startswith("/dev/shm/fastrtps_port") and target[-3:] in ("_el", "_sl") and os.path.exists(f"/dev/shm/{name}"):
            ports[name] = os.stat(f"/dev/shm/{name}").st_ino
    return ports


def port_free_domain() -> int:
    """A ROS domain none of whose shared-memory ports exists."""
    taken = {port_number(name) for name in os.listdir("/dev/shm")} - {None}
    return next(d for d in range(1, 233) if not any(in_domain(p, d) for p in taken))


@pytest.mark.component
def test_ports_a_killed_writer_left_are_removed_and_a_live_participants_kept(tmp_path):
    """The port files that outlive everyone who used them (Fast DDS would reopen them with their creator's
    capacity and timeout) go; the ports of a live participant, which it maps, stay and it keeps running."""
    import time

    from panda_common.dds import SHM_DIR, clean_stale_shm

    domain = port_free_domain()
    stale = leave_stale_ports(domain, tmp_path)
    own = [name for name in stale if in_domain(port_number(name), domain)]
    assert own, f"no port of domain {domain} was left: {sorted(stale)}"
    env = {**os.environ, "ROS_DOMAIN_ID": str(port_free_domain())}  # not `domain`: its stale ports would be reused
    hold = "import rclpy, time; from rclpy.node import Node; rclpy.init(); n = Node('live'); print('up', flush=True); time.sleep(120)"
    before = set(os.listdir(SHM_DIR))
    live = subprocess.Popen([sys.executable, "-c", hold], env=env, stdout=subprocess.PIPE, text=True)
    try:
        assert live.stdout.readline().strip() == "up"
        time.sleep(1.0)
        live_ports = {f for f in set(os.listdir(SHM_DIR)) - before if port_number(f) is not None}
        assert live_ports, "the live participant made no port"
        clean_stale_shm(min_port_age_s=0.0)
        assert not [name for name in own if os.path.exists(f"{SHM_DIR}/{name}")]
        assert all(os.path.exists(f"{SHM_DIR}/{name}") for name in live_ports)
        assert live.poll() is None
    finally:
        live.kill()
        live.wait(timeout=10)


# Publishes what the sim bridge publishes at 1 kHz (joint states, /clock, two ground-truth poses) and a 30 Hz
# 128x128 camera image, numbered, with the nodes' transports ("node") or Fast DDS's defaults ("default").
STREAMS = r'''
import os, sys, time
import rclpy
from rclpy.node import Node
from geometry_msgs.msg import PoseStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Image, JointState
from panda_common import topics
from panda_common.dds import use_transports
transports, count, progress = sys.argv[1], int(sys.argv[2]), sys.argv[3]
''' + REPORT_PROGRESS + r'''
if transports != "default":
    use_transports(transports)
rclpy.init()
n = Node("dds_streams")
streams = (topics.JOINT_STATES, topics.CLOCK_TOPIC, topics.GT_EE_POSE, topics.GT_OBJECT_POSE, topics.CAMERA_IMAGE)
types = (JointState, Clock, PoseStamped, PoseStamped, Image)
pubs = [n.create_publisher(t, s.name, topics.qos_for(s)) for t, s in zip(types, streams)]
deadline = time.monotonic() + 30
while time.monotonic() < deadline and min(p.get_subscription_count() for p in pubs) == 0:
    time.sleep(0.02)
time.sleep(0.5)
js, clock, pose, image = JointState(), Clock(), PoseStamped(), Image()
js.name = [f"panda_joint{k + 1}" for k in range(7)]
js.position, js.velocity, js.effort = [0.0] * 7, [0.0] * 7, [0.0] * 7
pose.header.frame_id = image.header.frame_id = "world"
image.height = image.width = 128; image.encoding = "rgb8"; image.step = 3 * 128; image.data = bytes(3 * 128 * 128)
t0 = time.monotonic()
for i in range(count):
    wait = t0 + i * 1e-3 - time.monotonic()
    if wait > 0:
        time.sleep(wait)
    elif wait < -0.005:
        # Behind (a loaded host): go on at 1 kHz from here rather than catch up in a burst, so that a stall
        # of s seconds receives at most ~1000 s steps, what the recorder's port is sized for.
        t0 -= wait
    js.header.stamp.sec, js.header.stamp.nanosec = divmod(i * 1_000_000, 10**9)
    js.position[0] = float(i)
    clock.clock = pose.header.stamp = js.header.stamp
    pubs[0].publish(js); pubs[1].publish(clock); pubs[2].publish(pose); pubs[3].publish(pose)
    if i % 33 == 0:
        image.header.stamp = js.header.stamp
        pubs[4].publish(image)
    if i % 50 == 0:
        report_progress(progress, i + 1)
report_progress(progress, count)
time.sleep(1.0)
'''


@pytest.mark.component
@pytest.mark.parametrize("transports", ["node", "default"])
def test_a_recorder_stopped_for_seconds_loses_nothing_the_nodes_publish(install_dir, tmp_path, transports):
    """bag_recorder is SIGSTOPped for at least 2.5 s while a node publishes ~4 kHz of small messages and a
    30 Hz image; with the nodes' transports the bag holds every message. With Fast DDS's defaults the same
    stall loses most of itself (the writer's 512 KiB segment recycles what the recorder has not taken):
    the case the profiles exist for, and the proof that the stall is long enough to matter."""
    import signal
    import time

    import numpy as np

    from bags.reader import BagReader
    from ros_processes import executable, process, read_progress, wait_until

    count, during_stall = 6000, 2000
    bag, progress = tmp_path / "bag", tmp_path / "progress"
    domain = port_free_domain()  # the recorder's reading of stale ports is the next test's
    env = {"ROS_DOMAIN_ID": str(domain)}

    def published() -> int:
        return read_progress(progress)

    names = "[/joint_states,/clock,/sim/ground_truth/ee_pose,/sim/ground_truth/object_pose,/camera/image_raw]"
    recorder = [executable("bag_recorder"), "--ros-args", "-p", f"output:={bag}", "-p", f"topics:={names}"]
    with process(recorder, tmp_path / "recorder.log", env) as rec:
        with process([sys.executable, "-c", STREAMS, transports, str(count), str(progress)],
                     tmp_path / "publisher.log", env) as pub:
            assert wait_until(lambda: published() >= 1000, 60), (tmp_path / "publisher.log").read_text()
            os.kill(rec.pid, signal.SIGSTOP)
            try:
                stopped_at, since = published(), time.monotonic()
                # At least 2.5 s, and at least `during_stall` steps published meanwhile (a loaded host's
                # publisher runs late); under 8 s, well inside the recorder's 10 s healthy-check timeout.
                while time.monotonic() - since < 8.0 and (
                        time.monotonic() - since < 2.5 or published() - stopped_at < during_stall):
                    time.sleep(0.05)
                stalled_for = published() - stopped_at
            finally:
                os.kill(rec.pid, signal.SIGCONT)
            assert stalled_for >= during_stall, f"the publisher ran only {stalled_for} steps during the stall"
            assert wait_until(lambda: pub.poll() is not None, 60), "publisher did not finish"
            assert pub.returncode == 0, (tmp_path / "publisher.log").read_text()
        rec.send_signal(signal.SIGINT)
        assert rec.wait(timeout=30) == 0, (tmp_path / "recorder.log").read_text()
    with BagReader(bag, repair=False) as reader:
        got = reader.topics
        js = np.sort(reader.joint_states().q[:, 0])
    images = -(-count // 33)
    if transports == "node":
        lost = count - len(np.unique(js))
        assert lost == 0, f"{lost} of {count} joint states lost, {stalled_for} published during the stall"
        np.testing.assert_array_equal(js, np.arange(count))
        assert {t: n for t, (_, n) in got.items()} == {
            "/joint_states": count, "/clock": count, "/sim/ground_truth/ee_pose": count,
            "/sim/ground_truth/object_pose": count, "/camera/image_raw": images}, got
    else:
        assert len(js) < count - during_stall // 2, f"the defaults kept {len(js)} of {count} joint states"


@pytest.mark.component
def test_the_recorder_reads_no_port_a_killed_writer_left(install_dir, tmp_path):
    """bag_recorder started in a domain whose ports a SIGKILLed default-profile writer left takes their numbers
    with ports of its own (its profile's capacity and timeout), not the stale files: Fast DDS would reopen those
    with their creator's 512 descriptors and 1 s healthy-check timeout (an ad-hoc trial of the stall test above
    in such a domain, before bag_recorder cleaned them, kept 3544 of 6000 messages)."""
    import signal
    import time

    from panda_common.dds import PORT_MIN_AGE_S
    from ros_processes import executable, process, wait_until

    domain = port_free_domain()
    stale = leave_stale_ports(domain, tmp_path)
    assert stale, "no stale port was left to test on"
    time.sleep(PORT_MIN_AGE_S)  # the clean leaves younger ports alone
    log = tmp_path / "recorder.log"
    recorder = [executable("bag_recorder"), "--ros-args", "-p", f"output:={tmp_path / 'bag'}", "-p", "topics:=[/stale]"]
    with process(recorder, log, {"ROS_DOMAIN_ID": str(domain)}) as rec:
        assert wait_until(lambda: " to " in log.read_text(), 60), log.read_text()
        ports = own_ports(rec.pid)
        assert set(ports) & set(stale), f"the recorder took none of the stale ports' numbers: {sorted(ports)}, {sorted(stale)}"
        assert not set(ports.values()) & {inode for inode, _ in stale.values()}, "the recorder reads a port a killed process left"
        rec.send_signal(signal.SIGINT)
        assert rec.wait(timeout=30) == 0, log.read_text()
