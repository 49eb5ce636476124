"""Layer 8, recording: what an arm did, kept in the formats the robotics world opens.

- :mod:`~armlab.recording.messages`: armlab's data as ROS 2 messages (rosbags'
  typestore), the topics' names and types;
- :mod:`~armlab.recording.writer`: :class:`Recording`, a rosbag2 directory (MCAP storage)
  written as the arm moves;
- :mod:`~armlab.recording.reader`: :func:`load`, a recording's joint samples as arrays;
- :mod:`~armlab.recording.plots`: a recording's figures, commanded against measured
  (matplotlib, imported only when a figure is asked for);
- :mod:`~armlab.recording.ros_trajectory`: an untrusted ``JointTrajectory`` (from a ROS 2
  peer) checked and sampled into armlab's motion.
"""

from armlab.recording.errors import RecordingError, ReplayMismatchError
from armlab.recording.messages import DiagnosticEntry, Level
from armlab.recording.reader import Planned, Recorded, Samples, load
from armlab.recording.writer import Recording

__all__ = ["DiagnosticEntry", "Level", "Planned", "Recorded", "Recording", "RecordingError",
           "ReplayMismatchError", "Samples", "load"]
