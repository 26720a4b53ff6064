"""The RRBot behind real ROS 1, with the interface Gazebo + ros_control gave the course.

* :mod:`.node` — ``rrbot ros``: the physics robot as a ROS node (topics, Gazebo services);
* :mod:`.backend` — :func:`~.backend.simulate_ros`, the ``ros`` backend of the experiments;
* :mod:`.controller_node` — the experiment's controller as its own ROS node process;
* :mod:`.msgs` — gazebo_msgs generated at run time with genpy from ``gazebo_msgs/``;
* :mod:`.master` — finding or starting a loopback-only ROS master;
* :mod:`.example_client` — a student-style rospy LQR script (system ``python3``).

Nothing here imports rospy at import time, so ``rrbot`` works where ROS is missing.
"""
