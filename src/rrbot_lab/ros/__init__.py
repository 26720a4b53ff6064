"""The RRBot behind real ROS 1, with the interface Gazebo + ros_control gave the course.

* :mod:`.node` — ``rrbot ros``: the physics robot as a ROS node (topics, Gazebo services);
* :mod:`.backend` — :func:`~.backend.simulate_ros`, the ``ros`` backend of the experiments;
* :mod:`.controller_node` — the experiment's controller as its own ROS node process;
* :mod:`.world` — Gazebo's world topics and services (link/model states, wrenches …);
* :mod:`.controllers` — ros_control's PID, joint controllers and controller manager (no ROS);
* :mod:`.ros_control` — that controller manager over ROS (services, command topics);
* :mod:`.instances` — one simulator per master (finding the ``/gazebo`` already there);
* :mod:`.msgs` — gazebo_msgs and controller_manager_msgs generated at run time with genpy;
* :mod:`.master` — finding or starting a loopback-only ROS master;
* :mod:`.example_client` — a student-style rospy LQR script (system ``python3``).

Nothing here imports rospy at import time, so ``rrbot`` works where ROS is missing.
"""
