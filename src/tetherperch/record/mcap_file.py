"""A :class:`~tetherperch.record.recording.Recording` as an MCAP file of ROS 2 messages.

The file has the ``ros2`` profile: CDR messages, each channel's schema the ``ros2msg`` text
of record/ros2_msgs.py, zstd-compressed chunks and a summary section (an index Foxglove,
PlotJuggler and ``ros2 bag play`` seek with). It is written with ``mcap`` and
``mcap-ros2-support`` (the ``ros`` extra) to memory, then put in place whole
(``io.write_bytes_atomic``): an error leaves no file.
"""

from __future__ import annotations

import importlib.util
import io
from pathlib import Path

from tetherperch.errors import UserError
from tetherperch.io import check_out_file, write_bytes_atomic
from tetherperch.record.recording import Recording
from tetherperch.record.ros2 import TOPICS, messages
from tetherperch.record.ros2_msgs import DISTRO, schema_text

__all__ = [
    "METADATA_NAME",
    "check_record_path",
    "encode_mcap",
    "require_ros_extra",
    "write_recording",
]

#: The name of the file's metadata record (the run's facts, as strings).
METADATA_NAME = "tetherperch"


def require_ros_extra(option: str = "--record") -> None:
    """UserError when mcap-ros2-support (the ``ros`` extra) is not installed."""
    if importlib.util.find_spec("mcap_ros2") is None:
        raise UserError(
            f"{option}: needs mcap and mcap-ros2-support; expected the ros extra "
            "(pip install 'tetherperch[ros]')"
        )


def check_record_path(path: str, option: str = "--record") -> Path:
    """The path of ``--record FILE.mcap``, checked before any work.

    Raises:
        UserError: one line naming ``option`` and the path: not ``.mcap``, a folder, its
            folder missing or not writable, or the ros extra not installed.
    """
    p = check_out_file(path, ".mcap", option)
    require_ros_extra(option)
    return p


def encode_mcap(rec: Recording) -> bytes:
    """The MCAP file of ``rec``: every message of :func:`~tetherperch.record.ros2.messages`,
    and a metadata record with the source, the frames and ``rec.metadata``."""
    from mcap_ros2.writer import Writer

    buf = io.BytesIO()
    writer = Writer(buf)
    schemas = {}
    for typ in dict.fromkeys(TOPICS.values()):
        schemas[typ] = writer.register_msgdef(typ, schema_text(typ))
    seq: dict[str, int] = {}
    for m in messages(rec):
        seq[m.topic] = seq.get(m.topic, -1) + 1
        writer.write_message(
            m.topic, schemas[TOPICS[m.topic]], m.data, log_time=m.log_time_ns,
            publish_time=m.log_time_ns, sequence=seq[m.topic],
        )  # fmt: skip
    meta = {
        "source": rec.source,
        "outcome": rec.outcome,
        "ros_distro": DISTRO,
        "frames": "map: ENU world, origin on the branch axis, x along it; base_link: FLU",
        "clock": "simulated time from the run's start",
        **dict(rec.metadata),
    }
    writer.add_metadata(METADATA_NAME, meta)
    writer.finish()
    return buf.getvalue()


def write_recording(path: Path | str, rec: Recording) -> Path:
    """Encode ``rec`` and write it to ``path`` whole (temporary name, then rename)."""
    data = encode_mcap(rec)
    write_bytes_atomic(path, data)
    return Path(path)
