"""ROS 2 glue shared by the emulation's nodes: QoS profiles, parameters, layout, wire
format and the process runtime. ``protocol`` and ``layout`` are pure; the rest imports
rclpy."""
