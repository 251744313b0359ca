"""DDS transport settings the graph applies to a process before its rclpy participant exists: the
nodes' larger shared-memory segment and the recorder's deeper port, UDP alone for a node that
replaces a killed one, and the removal of the shared-memory files dead processes left.

Fast DDS reads its XML profile from ``FASTRTPS_DEFAULT_PROFILES_FILE`` when the participant is
made; ``config/fastdds_node.xml`` and ``config/fastdds_recorder.xml`` say why they differ from Fast
DDS's defaults (together: a reader starved for up to ~3 s loses nothing). A profile or builtin
transport the user chose, or another RMW, is left alone.
"""
from __future__ import annotations

import contextlib
import os
import re
import time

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

# A port file younger than this is left alone: a participant creating it maps it within
# milliseconds, and one of another graph starting beside this clean may not have yet.
PORT_MIN_AGE_S = 2.0


def clean_stale_shm(directory: str = SHM_DIR, min_port_age_s: float = PORT_MIN_AGE_S) -> int:
    """Remove Fast DDS shared-memory files that no live process holds; how many were removed.

    Segments: a process killed with SIGKILL leaves its segments behind (``fastrtps_<id>``), and with
    hundreds of them a new graph's participants were seen to find each other seconds late (a
    test's observer matched the policy's publisher 49–176 actions after it began). Fast DDS keeps
    an exclusive lock on ``<file>_el`` while a participant uses ``<file>``; a file whose lock can
    be taken belongs to nobody (the check Fast DDS's own ``fastdds shm clean`` makes).

    Ports (``fastrtps_port<N>``): a port keeps its reference count in itself and the last process
    to close it removes it, so one a killed process had open (a writer, most often) stays after
    every other user exits cleanly and removes its ``_el``/``_sl`` lock file; Fast DDS's zombie test
    and ``fastdds shm clean``, which look for an unlocked lock file, pass it over. Fast DDS reopens
    such a port with its creator's capacity and healthy-check timeout, not those of the profile of
    the process opening it: a recorder on a port left by a default-profile process lost 2456 of
    6000 messages of a 2.5 s stall (an ad-hoc trial of test_dds_profile's stall test). A port is
    removed when it is this user's, older than ``min_port_age_s``, no lock on it is held (a live
    reader holds ``_el`` or ``_sl``) and no process maps it (readers and writers both map a port;
    ``/proc/<pid>/maps`` names it with its inode), checked twice, the second time just before the
    removal. What is left: a process whose maps cannot be read is not counted (here: PID 1, the
    sandbox's init), and one that opens an old port between that check and the removal (Fast DDS
    takes milliseconds to map it) would lose it; the launcher cleans before it starts any node."""
    removed = 0
    try:
        names = os.listdir(directory)
    except OSError:
        return 0
    for name in names:
        if not (name.startswith("fastrtps_") and name.endswith("_el")) or _PORT.match(name):
            continue
        if _lock_held(os.path.join(directory, name)):
            continue  # a live participant's
        base = name[:-len("_el")]
        removed += _unlink(directory, (base, name, f"sem.{base}_mutex"))
    mapped = _mapped_inodes(directory)
    now, me = time.time(), os.getuid()
    candidates = {}
    for name in names:
        if not _PORT.fullmatch(name):
            continue
        try:
            info = os.stat(os.path.join(directory, name))
        except FileNotFoundError:
            continue
        if info.st_uid != me or info.st_ino in mapped or now - info.st_mtime < min_port_age_s:
            continue
        if not any(_lock_held(os.path.join(directory, name + suffix)) for suffix in ("_el", "_sl")):
            candidates[name] = info.st_ino
    if candidates:
        mapped = _mapped_inodes(directory)
    for name, inode in candidates.items():
        if inode not in mapped:
            removed += _unlink(directory, (name, f"sem.{name}_mutex", name + "_el", name + "_sl"))
    return removed


_PORT = re.compile(r"fastrtps_port\d+")


def _lock_held(lock_path: str) -> bool:
    """Whether some process holds a lock on ``lock_path``: False when the file does not exist, True
    when it cannot be opened (another user's, so not ours to judge)."""
    import fcntl

    try:
        fd = os.open(lock_path, os.O_RDWR)
    except FileNotFoundError:
        return False
    except OSError:
        return True
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        fcntl.lockf(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        return True
    finally:
        os.close(fd)
    return False


def _mapped_inodes(directory: str) -> set[int]:
    """Inodes of the files in ``directory`` that a process whose maps can be read has mapped."""
    prefix = directory.rstrip("/") + "/"
    inodes: set[int] = set()
    for entry in os.scandir("/proc"):
        if not entry.name.isdigit():
            continue
        try:
            with open(f"/proc/{entry.name}/maps", encoding="utf-8", errors="replace") as maps:
                for line in maps:
                    fields = line.split(None, 5)
                    if len(fields) == 6 and fields[5].startswith(prefix):
                        inodes.add(int(fields[4]))
        except OSError:
            continue  # exited while we looked, or not ours to read
    return inodes


def _unlink(directory: str, names: tuple[str, ...]) -> int:
    """Remove what exists of ``names``; how many were removed (one gone already, or another user's in
    the sticky /dev/shm, is skipped)."""
    count = 0
    for name in names:
        with contextlib.suppress(OSError):
            os.unlink(os.path.join(directory, name))
            count += 1
    return count
