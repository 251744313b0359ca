"""A rosbag2 writer (rosbags) that a SIGKILL costs at most the last flush period.

rosbags' :class:`~rosbags.rosbag2.Writer` writes ``metadata.yaml`` (and, for
mcap, the summary and footer) only in ``close()``; a killed recorder would
leave a bag no tool reads. :class:`DurableWriter` calls :meth:`flush` every
``flush_period``:

- mcap: the pending chunk is closed and written (message indexes included)
  and the file buffer is pushed to the OS, so every flushed message survives
  a killed process; what is missing then is only the summary and footer,
  which :func:`bags.recovery.recover` appends.
- sqlite3: the open transaction is committed (WAL journal, so a kill
  mid-transaction loses only that transaction and never blocks readers).

Each flush also rewrites ``metadata.yaml`` atomically (write + rename) with
the counts so far, so a killed bag already has a metadata file that
``ros2 bag info`` reads. ``close()`` is rosbags' own and writes the final
metadata, summary and footer.

The storage internals used (``McapWriter.close_chunk``/``bio``,
``Sqlite3Writer.conn``) are those of rosbags 0.11.9 (pinned).
"""
from __future__ import annotations

import time
from io import StringIO
from pathlib import Path
from collections.abc import Sequence
from typing import Any

from rosbags.interfaces import Connection, ConnectionExtRosbag2, Qos
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.metadata import dump_qos_v9
from ruamel.yaml import YAML

from bags.typestore import typestore

STORAGES = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}
BAG_VERSION = 9  # rosbag2 metadata version of Jazzy


def storage_plugin(name: str) -> StoragePlugin:
    try:
        return STORAGES[name]
    except KeyError:
        raise ValueError(f"storage must be one of {tuple(STORAGES)}, got {name!r}") from None


def metadata_text(storage_id: str, file_name: str, topics: list[tuple[Connection, int]],
                  start_ns: int, end_ns: int, custom_data: dict[str, str] | None = None) -> str:
    """``metadata.yaml`` content, the same layout rosbags' Writer.close() writes (version 9)."""
    count = sum(n for _, n in topics)
    start = start_ns if count else 0
    duration = max(0, end_ns - start_ns) if count else 0
    info = {
        "version": BAG_VERSION,
        "storage_identifier": storage_id,
        "relative_file_paths": [file_name],
        "duration": {"nanoseconds": duration},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": count,
        "topics_with_message_count": [
            {"topic_metadata": {"name": c.topic, "type": c.msgtype,
                                "serialization_format": c.ext.serialization_format
                                if isinstance(c.ext, ConnectionExtRosbag2) else "cdr",
                                "offered_qos_profiles": dump_qos_v9(
                                    list(c.ext.offered_qos_profiles)
                                    if isinstance(c.ext, ConnectionExtRosbag2) else []),
                                "type_description_hash": c.digest},
             "message_count": n}
            for c, n in topics],
        "compression_format": "",
        "compression_mode": "",
        "files": [{"path": file_name, "starting_time": {"nanoseconds_since_epoch": start},
                   "duration": {"nanoseconds": duration}, "message_count": count}],
        "custom_data": custom_data or None,
        "ros_distro": "rosbags",
    }
    yaml = YAML(typ="safe")
    yaml.default_flow_style = False
    out = StringIO()
    yaml.dump({"rosbag2_bagfile_information": info}, out)
    return out.getvalue()


def write_metadata_atomically(bag_dir: Path, text: str) -> None:
    tmp = bag_dir / "metadata.yaml.tmp"
    tmp.write_text(text, "utf8")
    tmp.replace(bag_dir / "metadata.yaml")


class DurableWriter:
    """rosbags Writer + periodic flush. Not thread-safe: call from one thread."""

    def __init__(self, path: Path | str, storage: str = "mcap", flush_period: float = 1.0) -> None:
        if not flush_period > 0:
            raise ValueError(f"flush_period must be > 0 s, got {flush_period}")
        self.path = Path(path)
        self.storage_id = storage
        self.flush_period = float(flush_period)
        self._writer = Writer(self.path, version=BAG_VERSION, storage_plugin=storage_plugin(storage))
        self._writer.open()
        self._file_name = self._writer.storage.path.name
        self._store = typestore()
        self._last_flush = time.monotonic()
        self._dirty = False
        self.flushes = 0
        if storage == "sqlite3":
            conn = self._writer.storage.conn
            conn.commit()
            conn.execute("PRAGMA journal_mode=WAL")
            # Durability against a killed process, not power loss: the OS keeps the pages.
            conn.execute("PRAGMA synchronous=OFF")
        self.flush()

    @property
    def file_name(self) -> str:
        return self._file_name

    def add_connection(self, topic: str, msgtype: str, qos: Sequence[Qos] = ()) -> Connection:
        """Register a topic; ``msgtype`` must be in the shared typestore (KeyError otherwise)."""
        if msgtype not in self._store.fielddefs:
            raise KeyError(f"type {msgtype} is not in the shared typestore")
        return self._writer.add_connection(topic, msgtype, typestore=self._store,
                                           offered_qos_profiles=list(qos))

    def write(self, connection: Connection, timestamp_ns: int, data: bytes | memoryview) -> None:
        self._writer.write(connection, timestamp_ns, data)
        self._dirty = True

    def serialize_and_write(self, connection: Connection, timestamp_ns: int, msg: Any) -> None:
        """For bags written from Python objects (not the recorder's hot path)."""
        self.write(connection, timestamp_ns, self._store.serialize_cdr(msg, connection.msgtype))

    def flush_if_due(self) -> bool:
        if time.monotonic() - self._last_flush >= self.flush_period:
            self.flush()
            return True
        return False

    def flush(self) -> None:
        """Make everything written so far survive a killed process, and rewrite metadata.yaml."""
        self._last_flush = time.monotonic()
        storage = self._writer.storage
        if self.storage_id == "mcap":
            if storage.chunk.bio.tell():
                storage.close_chunk()
            storage.bio.flush()
        else:
            storage.conn.commit()
        write_metadata_atomically(self.path, self.metadata())
        self._dirty = False
        self.flushes += 1

    def metadata(self) -> str:
        w = self._writer
        topics = [(c, w.counts[c.id]) for c in w.connections]
        return metadata_text(self.storage_id, self.file_name, topics, w.min_timestamp, w.max_timestamp,
                             w.custom_data)

    def message_counts(self) -> dict[str, int]:
        return {c.topic: self._writer.counts[c.id] for c in self._writer.connections}

    def close(self) -> None:
        """Finalize: rosbags writes the summary (mcap), the last commit and metadata.yaml."""
        if self._writer.storage is not None:
            self._writer.close()
            if self.storage_id == "sqlite3":
                _checkpoint_sqlite(self._writer.path / self.file_name)

    def __enter__(self) -> DurableWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _checkpoint_sqlite(db: Path) -> None:
    """Fold the WAL back into the database so the bag is one .db3 file again."""
    import sqlite3
    conn = sqlite3.connect(str(db))
    try:
        conn.execute("PRAGMA wal_checkpoint(TRUNCATE)")
        conn.execute("PRAGMA journal_mode=DELETE")
    finally:
        conn.close()
