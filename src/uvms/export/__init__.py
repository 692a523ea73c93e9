"""Runs in other tools: a run folder as a ROS 2 bag (MCAP) for ``ros2 bag play``, RViz and Foxglove.

``write_ros2_bag(run_dir, out, decimate=1)`` (:mod:`uvms.export.rosbag`) writes the bag and a Foxglove layout
beside the run (``check_bag_target(out)`` says beforehand what would stop it); ``docs/ros2.md`` says what is in it. The exporters read the run folder alone (and the vehicle it
names): they never rebuild a scenario. rosbags is the optional extra ``ros``, imported when a bag is written.
"""

from uvms.export.rosbag import BagReport, check_bag_target, write_ros2_bag

__all__ = ["BagReport", "check_bag_target", "write_ros2_bag"]
