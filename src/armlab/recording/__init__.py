"""Layer 8, recording: What an arm did, kept in the formats the robotics world opens.

- :mod:`~armlab.recording.messages`: armlab's data as ROS 2 messages (rosbags'
  typestore), the topics' names and types;
- :mod:`~armlab.recording.writer`: :class:`Recording`, a rosbag2 directory (MCAP storage)
  written as the arm moves;
- :mod:`~armlab.recording.reader`: :func:`load`, a recording's joint samples as arrays.
"""
