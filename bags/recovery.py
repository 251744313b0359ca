"""Make a bag whose recorder was killed readable again (what ``ros2 bag reindex`` does, and more).

A :class:`~bags.durable_writer.DurableWriter` killed by SIGKILL leaves:

- mcap: every flushed chunk, possibly one partly written record after them,
  and no summary or footer. :func:`recover` cuts the file after the last
  complete record and appends an empty-summary DataEnd + Footer (a valid
  MCAP without index: readers scan it).
- sqlite3: the database plus its ``-wal`` file; recovery checkpoints the WAL.
- in both: a ``metadata.yaml`` up to a second old (or none if killed in the
  first second), rewritten here from what the storage really holds.

:func:`needs_recovery` is cheap (reads the file end) and is what the bag
reader calls before opening every bag.
"""
from __future__ import annotations

import os
import sqlite3
import struct
from dataclasses import dataclass
from pathlib import Path

from bags.durable_writer import metadata_text, write_metadata_atomically

MCAP_MAGIC = b"\x89MCAP0\r\n"
OP_HEADER, OP_FOOTER, OP_DATA_END = 0x01, 0x02, 0x0F
# Data-section record opcodes a rosbags / rosbag2 writer emits.
DATA_OPS = frozenset({0x03, 0x04, 0x05, 0x06, 0x07, 0x09, 0x0A, 0x0C, 0x0D})


class RecoveryError(RuntimeError):
    """The bag cannot be made readable (nothing recoverable in it)."""


@dataclass(frozen=True)
class RecoveryReport:
    bag: Path
    storage: str
    kept_bytes: int = 0
    dropped_bytes: int = 0
    rewrote_metadata: bool = False

    def describe(self) -> str:
        cut = f", dropped {self.dropped_bytes} B of an incomplete record" if self.dropped_bytes else ""
        return f"recovered {self.storage} bag {self.bag}{cut}; metadata.yaml rewritten"


def storage_file(bag_dir: Path) -> tuple[str, Path]:
    bag_dir = Path(bag_dir)
    if not bag_dir.is_dir():
        raise RecoveryError(f"{bag_dir} is not a bag directory")
    for storage, suffix in (("mcap", ".mcap"), ("sqlite3", ".db3")):
        files = sorted(bag_dir.glob(f"*{suffix}"))
        if len(files) > 1:
            raise RecoveryError(f"{bag_dir} holds {len(files)} {suffix} files; split bags are not supported")
        if files:
            return storage, files[0]
    raise RecoveryError(f"{bag_dir} holds no .mcap or .db3 storage file")


def _mcap_complete(path: Path) -> bool:
    size = path.stat().st_size
    if size < 2 * len(MCAP_MAGIC) + 37:
        return False
    with path.open("rb") as f:
        f.seek(-37, os.SEEK_END)
        tail = f.read()
    return tail[-8:] == MCAP_MAGIC and tail[0] == OP_FOOTER


def needs_recovery(bag_dir: Path) -> bool:
    storage, path = storage_file(bag_dir)
    if not (Path(bag_dir) / "metadata.yaml").is_file():
        return True
    if storage == "mcap":
        return not _mcap_complete(path)
    wal = path.with_name(path.name + "-wal")
    return wal.exists() and wal.stat().st_size > 0


def recover(bag_dir: Path | str) -> RecoveryReport:
    """Repair ``bag_dir`` in place so that rosbags (and ROS 2 tools) read everything it holds."""
    bag_dir = Path(bag_dir)
    storage, path = storage_file(bag_dir)
    kept = dropped = 0
    if storage == "mcap":
        if not _mcap_complete(path):
            kept, dropped = _close_mcap(path)
            _reindex_mcap(path)
    else:
        _checkpoint(path)
    _rewrite_metadata(bag_dir, storage, path)
    return RecoveryReport(bag_dir, storage, kept, dropped, True)


def _close_mcap(path: Path) -> tuple[int, int]:
    """Cut after the last complete data record and append DataEnd + Footer. Returns (kept, dropped) bytes."""
    with path.open("r+b") as f:
        data = f.read()
        if not data.startswith(MCAP_MAGIC):
            raise RecoveryError(f"{path} is not an MCAP file (bad magic)")
        pos = len(MCAP_MAGIC)
        end = pos
        while pos + 9 <= len(data):
            op = data[pos]
            (length,) = struct.unpack_from("<Q", data, pos + 1)
            record_end = pos + 9 + length
            if record_end > len(data):
                break  # the record the kill interrupted
            if op == OP_HEADER and pos == len(MCAP_MAGIC):
                pass
            elif op not in DATA_OPS:
                break  # a summary section or garbage: keep only the data section
            pos = end = record_end
        if end == len(MCAP_MAGIC):
            raise RecoveryError(f"{path} holds no complete MCAP header")
        f.seek(end)
        f.truncate()
        f.write(bytes([OP_DATA_END]) + struct.pack("<QI", 4, 0))
        f.write(bytes([OP_FOOTER]) + struct.pack("<QQQI", 20, 0, 0, 0))
        f.write(MCAP_MAGIC)
    return end, len(data) - end


def _reindex_mcap(path: Path) -> None:
    """Rewrite a closed-but-unindexed MCAP with chunk indexes and summary (rosbags reads unindexed
    files only when every message is in timestamp order, which receive times need not be)."""
    import shutil
    import tempfile

    from rosbags.interfaces import ConnectionExtRosbag2
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.rosbag2.storage_mcap import McapReader

    from bags.typestore import typestore

    store = typestore()
    reader = McapReader(path)
    try:
        reader.open()
    except Exception as exc:  # noqa: BLE001 - any parse failure means: unrecoverable
        raise RecoveryError(f"{path} cannot be read even after repair: {exc}") from exc
    with tempfile.TemporaryDirectory(dir=path.parent) as tmp:
        out = Path(tmp) / path.stem
        writer = Writer(out, version=9, storage_plugin=StoragePlugin.MCAP)
        writer.open()
        try:
            conns = {}
            for c in reader.connections:
                ext = c.ext if isinstance(c.ext, ConnectionExtRosbag2) else ConnectionExtRosbag2("cdr", [])
                digest = c.digest or (store.hash_rihs01(c.msgtype) if c.msgtype in store.fielddefs else "")
                conns[c.id] = writer.add_connection(
                    c.topic, c.msgtype, msgdef=c.msgdef.data if c.msgdef.data else None,
                    rihs01=digest or None, typestore=store, serialization_format=ext.serialization_format,
                    offered_qos_profiles=ext.offered_qos_profiles)
            for conn, ts, data in reader.messages_scan(reader.connections):
                writer.write(conns[conn.id], ts, data)
        finally:
            reader.close()
            writer.close()
        shutil.move(str(out / f"{path.stem}.mcap"), str(path))


def _checkpoint(db: Path) -> None:
    conn = sqlite3.connect(str(db))
    try:
        conn.execute("PRAGMA wal_checkpoint(TRUNCATE)")
        conn.execute("PRAGMA journal_mode=DELETE")
    except sqlite3.DatabaseError as exc:
        raise RecoveryError(f"{db} is not a readable sqlite3 database: {exc}") from exc
    finally:
        conn.close()


def _rewrite_metadata(bag_dir: Path, storage: str, path: Path) -> None:
    """metadata.yaml from the storage's own contents (counts, times, QoS, hashes)."""
    from rosbags.rosbag2.storage_mcap import McapReader
    from rosbags.rosbag2.storage_sqlite3 import Sqlite3Reader

    reader = McapReader(path) if storage == "mcap" else Sqlite3Reader(path)
    try:
        reader.open()
    except Exception as exc:  # noqa: BLE001 - any parse failure means: unrecoverable
        raise RecoveryError(f"{path} cannot be read even after repair: {exc}") from exc
    try:
        counts: dict[int, int] = {}
        start, end = 2**63 - 1, 0
        for conn, ts, _ in reader.messages(reader.connections):
            counts[conn.id] = counts.get(conn.id, 0) + 1
            start, end = min(start, ts), max(end, ts)
        topics = [(c, counts.get(c.id, 0)) for c in reader.connections]
    finally:
        reader.close()
    write_metadata_atomically(bag_dir, metadata_text(storage, path.name, topics, start, end))


def main(args: list[str] | None = None) -> int:
    """python -m bags.recovery BAG_DIR [...]: repair bags of killed recordings in place."""
    import sys
    argv = sys.argv[1:] if args is None else args
    if not argv or "--help" in argv or "-h" in argv:
        print("usage: python -m bags.recovery BAG_DIR [BAG_DIR ...]\n\n"
              "Repairs bags whose recorder was killed (mcap footer, sqlite3 WAL, metadata.yaml).")
        return 0 if argv else 2
    status = 0
    for path in argv:
        try:
            print(recover(path).describe() if needs_recovery(Path(path)) else f"{path}: complete, untouched")
        except RecoveryError as exc:
            print(f"{path}: {exc}", file=sys.stderr)
            status = 2
    return status


if __name__ == "__main__":
    raise SystemExit(main())
