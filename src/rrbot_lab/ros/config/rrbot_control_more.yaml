# Controllers rrbot ros loads beside rrbot_control.yaml (which is the course's file, unchanged).
# Loaded onto the parameter server under /rrbot after it, as rosparam load would.
rrbot:
  # Effort Controllers (as rrbot_control_effort.yaml, the course's set-up) ----------------
  joint1_effort_controller:
    type: effort_controllers/JointEffortController
    joint: joint1
  joint2_effort_controller:
    type: effort_controllers/JointEffortController
    joint: joint2

  # Velocity Controllers (rrbot_control has none; gains chosen by rrbot-lab) --------------
  # PI on the velocity error, u = p e + i ∫e, e = ω_cmd − ω. With the URDF's inertias about
  # the joint axes (joint 2: 0.287 kg·m², joint 1: 0.57 to 2.2 kg·m²) and damping 0.7 N·m·s/rad
  # the loops J s² + (p + 0.7) s + i are well damped (ζ ≈ 1.4 on joint 2, ≥ 0.5 on joint 1),
  # settle in ≲ 1 s and are far inside the 1 kHz sampling limit (p h / J ≤ 0.035). i_clamp
  # 20 N·m lets the integral hold the largest gravity torque (17.7 N·m on joint 1, arm
  # horizontal); with control_toolbox's default i_clamp 0 the integral would do nothing.
  joint1_velocity_controller:
    type: effort_controllers/JointVelocityController
    joint: joint1
    pid: {p: 10.0, i: 50.0, d: 0.0, i_clamp: 20.0}
  joint2_velocity_controller:
    type: effort_controllers/JointVelocityController
    joint: joint2
    pid: {p: 10.0, i: 50.0, d: 0.0, i_clamp: 20.0}
