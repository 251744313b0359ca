"""DDS transport settings the graph applies to a process before its rclpy participant exists: the
nodes' larger shared-memory segment and the recorder's deeper port, UDP alone for a node that
replaces a killed one, and the removal of the shared-memory files dead processes left.

Fast DDS reads its XML profile from ``FASTRTPS_DEFAULT_PROFILES_FILE`` when the participant is
made; ``config/fastdds_node.xml`` and ``config/fastdds_recorder.xml`` say why they differ from Fast
DDS's defaults (together: a reader starved for up to ~3 s loses nothing). A profile or builtin
transport the user chose, or another RMW, is left alone.
"""
from __future__ import annotations

import os

from panda_common.paths import data_path

PROFILE_VARIABLES = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")


PROFILES = {"node": "fastdds_node.xml", "recorder": "fastdds_recorder.xml"}


def use_transports(role: str = "node", environ: dict | None = None) -> str | None:
    """Point Fast DDS at the profile of ``role`` ("node": the graph's nodes, "recorder": bag_recorder)
    in ``environ`` (default: this process's) unless the user set a profile, a builtin transport or
    another RMW; the profile's path, or None if left alone."""
    if role not in PROFILES:
        raise ValueError(f"unknown transport role {role!r}; one of {sorted(PROFILES)}")
    env = os.environ if environ is None else environ
    if any(env.get(v) for v in (*PROFILE_VARIABLES, "FASTDDS_BUILTIN_TRANSPORTS")):
        return None
    if env.get("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp") != "rmw_fastrtps_cpp":
        return None
    profile = data_path("panda_common", "config", PROFILES[role])
    if not profile.is_file():
        return None
    env["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(profile)
    return str(profile)


def restarted_after_kill_transports(environ: dict) -> bool:
    """Make a node that replaces a killed process of the graph talk over UDP alone (Fast DDS's
    ``FASTDDS_BUILTIN_TRANSPORTS=UDPv4``), in ``environ``; True if set.

    A process killed by a signal leaves its shared-memory port behind, and the other participants
    keep it open as the dead participant's locator. Its replacement takes the same port number,
    Fast DDS removes the "zombie" port and makes a new one, and the others go on writing into the
    old segment: the new process hears nothing over SHM (eProsima/Fast-DDS issues #5053 and #5469,
    PR #4728; their symptom was seen here once in three fresh-clone runs: a policy restarted
    after a SIGKILL received no ``/clock``, joint state or goal in 110 s). A participant that announces UDP locators only is
    sent to over UDP, which keeps no such state. Left alone: a transport or profile the user chose,
    another RMW."""
    if any(environ.get(v) for v in (*PROFILE_VARIABLES, "FASTDDS_BUILTIN_TRANSPORTS")):
        return False
    if environ.get("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp") != "rmw_fastrtps_cpp":
        return False
    environ["FASTDDS_BUILTIN_TRANSPORTS"] = "UDPv4"
    return True


SHM_DIR = "/dev/shm"


def clean_stale_shm(directory: str = SHM_DIR) -> int:
    """Remove Fast DDS shared-memory files that no live process holds; how many were removed.

    A process killed with SIGKILL leaves its segments and ports behind (``fastrtps_*``), and with
    hundreds of them a new graph's participants were seen to find each other seconds late (a
    test's observer matched the policy's publisher 49–176 actions after it began). Fast DDS keeps
    an exclusive lock on ``<file>_el`` while a participant uses ``<file>``; a file whose lock can
    be taken belongs to nobody (the check Fast DDS's own ``fastdds shm clean`` makes)."""
    import fcntl

    removed = 0
    try:
        names = os.listdir(directory)
    except OSError:
        return 0
    for name in names:
        if not (name.startswith("fastrtps_") and name.endswith("_el")):
            continue
        lock_path = os.path.join(directory, name)
        try:
            fd = os.open(lock_path, os.O_RDWR)
        except OSError:
            continue
        try:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                fcntl.lockf(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                continue  # held: a live participant's
            base = name[:-len("_el")]
            for stale in (base, name, f"sem.{base}_mutex"):
                try:
                    os.unlink(os.path.join(directory, stale))
                    removed += 1
                except FileNotFoundError:
                    pass
        finally:
            os.close(fd)
    return removed
