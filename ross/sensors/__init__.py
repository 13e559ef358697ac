"""Sensor data in memory and on disk: Navtech radar, lidar sweeps, IMU, ROS bags."""
