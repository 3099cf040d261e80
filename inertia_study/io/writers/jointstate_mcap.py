"""Trajectories as rosbag2 MCAP files of ``sensor_msgs/msg/JointState`` (ROS 2 cdr).

The file is what rosbag2 records: profile ``ros2``, schema ``sensor_msgs/msg/JointState`` in
``ros2msg`` with its dependencies, channel encoding ``cdr``, header stamps and log times
equal. Written with mcap's own :class:`~mcap.writer.Writer`, every CRC computed (each chunk's,
the data section's and the summary's), so a reader detects a flipped bit; reading them back
is :mod:`inertia_study.io.readers.jointstate_mcap` (which checks the chunk CRCs).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from inertia_study.io.codecs.jointstate_cdr import JOINT_STATE, JOINT_STATE_DEFINITION, encode
from inertia_study.io.codecs.mcap_records import METADATA_NAME
from inertia_study.io.writers.outputs import atomic_stream
from inertia_study.trajectory.trajectory import Trajectory

DEFAULT_TOPIC = "/joint_states"
DEFAULT_START_NS = 1_767_225_600 * 1_000_000_000  # 2026-01-01T00:00:00Z: stamp of t = 0 when writing


def write_jointstate_mcap(
    path: Path,
    trajectory: Trajectory,
    *,
    topic: str = DEFAULT_TOPIC,
    start_ns: int = DEFAULT_START_NS,
    frame_id: str = "",
    robot: str | None = None,
) -> None:
    """Write ``trajectory`` as JointState messages, atomically (:func:`~inertia_study.io.writers.outputs.atomic_stream`).

    With ``robot``, a metadata record ``inertia_study`` names it, so that reading the file
    back needs no ``--robot`` (:func:`inertia_study.io.readers.jointstate_mcap.recorded_robot`).

    Positions and velocities (JointState has no acceleration); header stamp = log time =
    ``start_ns + t`` [ns].

    Raises:
        OutputError: the file cannot be written (no partial file is left).

    """
    from mcap.writer import CompressionType, Writer

    stamps = start_ns + np.round(np.asarray(trajectory.t) * 1e9).astype(np.int64)
    payloads = encode(stamps, trajectory.joint_names, trajectory.q, trajectory.qd, frame_id=frame_id)
    with atomic_stream(path) as handle:
        writer = Writer(handle, compression=CompressionType.ZSTD, enable_crcs=True, enable_data_crcs=True)
        writer.start(profile="ros2", library="inertia-study")
        schema = writer.register_schema(JOINT_STATE, "ros2msg", JOINT_STATE_DEFINITION.encode())
        channel = writer.register_channel(topic, "cdr", schema)
        if robot is not None:
            writer.add_metadata(METADATA_NAME, {"robot": robot, "trajectory": trajectory.source})
        for k, stamp in enumerate(stamps.tolist()):
            writer.add_message(channel, stamp, payloads[k].tobytes(), stamp, sequence=k)
        writer.finish()
