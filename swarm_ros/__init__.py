"""ROS 2 glue shared by the emulation's nodes (the adapter layer): wire format
(``protocol``), QoS profiles, ROS parameters, layout, the process runtime, the launcher,
``ROS_DOMAIN_ID`` leases (``domains``) and Fast DDS shared-memory cleanup (``shm``).
``protocol``, ``layout``, ``settings``, ``launcher``, ``domains`` and ``shm`` need no rclpy;
``qos``, ``rosparams``, ``runtime`` and ``process`` import it."""
