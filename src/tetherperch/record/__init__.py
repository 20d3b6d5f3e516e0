"""Recordings users open in their own tools: a run as ROS 2 messages in an MCAP file.

``simulate --record``, ``flip --record`` and ``plan --record`` write one (docs/recording.md):
:mod:`~tetherperch.record.sources` turns a run into a
:class:`~tetherperch.record.recording.Recording`, :mod:`~tetherperch.record.ros2` into
messages (definitions in :mod:`~tetherperch.record.ros2_msgs`), and
:mod:`~tetherperch.record.mcap_file` writes them (the ``ros`` extra: mcap,
mcap-ros2-support).
"""
