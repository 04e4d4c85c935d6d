"""ROS 2 over Cyclone DDS without ROS: message types, conversions, the DDS shells (supervisor link,
on-robot follower, simulated robot). Importing :mod:`fingerdrive` never imports this package."""
