"""Sensor data in memory and on disk: Navtech radar, lidar scans, IMU, ROS bags."""
