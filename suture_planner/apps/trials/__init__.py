"""Trial recording: rosbag2 bags of a suturing trial (writing, reading, live recording, replay).

Kept light: importing the package loads neither rclpy nor rosbags; see the submodules.
"""
