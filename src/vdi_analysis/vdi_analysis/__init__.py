"""
Offline analysis of vdi recordings, without ROS: bags, run summaries, the estimator over a bag.

Pure modules: `bag` (rosbag2 MCAP reading and writing with rosbags), `runs` (closed-loop runs
from bags and their summaries), `parameter_files` (ROS 2 parameter files resolved as rcl does),
`reprocess` (the estimator's pure modules over a bag's sensor topics, as the node runs them).
"""
