# Simulated robot: every node of the graph on the sim backend. Loaded after
# config/platform.yaml (the robot description, robot.*, for every node).
#
# Each node's defaults are its parameter table (`ros2 param describe`); this
# file states only what the simulated graph sets differently. The defaults
# are the product's: the platform law (controller_node: controller
# platform, preset practical, sample_triggered) on the sim backend's
# rigid_body plant (sim.plant: one rigid body on three motor-driven wheels
# that can slip, with the robot.* platform). A row the law or the plant does
# not read is refused at start, naming it: sim.alpha, sim.f and the other
# Eq. 11 rows need "sim.plant: eq11"; kp, k1, k2 a paper law (controller
# kinematic, robust or adaptive).
hardware_node:
  ros__parameters:
    auto_activate: true           # standalone: configure and activate at start

trajectory_node:
  ros__parameters:
    start_ramp_s: 2.0             # start each run from rest (longer for heavy loads)
