"""ROS 2 bags in and out (the ``ros`` extra: rosbags): a people tracker's bag streamed into a
session, the answers written as a bag RViz and Foxglove open, a real scene exported as a bag."""
