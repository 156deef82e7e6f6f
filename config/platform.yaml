# The robot description, for every node ("/**": all of them). Its rows
# (robot.*: geometry, encoder resolution, drives, the physical platform) and
# their defaults are one table, omni_polar_control/core/params/robot_description.py,
# which every node declares: `ros2 param describe /controller_node robot.body_mass_kg`
# shows a value, its unit and its range. The defaults are the paper's robot
# (geometry, encoders: measured) and an assumed platform until the robot is
# identified (omni_polar_control/core/platform/description.py explains how the
# motor constants follow from a lifted wheel's alpha and beta).
#
# State here only what your robot measures differently, e.g.
#   robot.body_mass_kg: 14.2
#   robot.gear_ratio: 19.7
# (`identify` writes such an overlay: pass it after this file).
#
# Load it first, then the node file: bringup does so by default
#   bringup --sim            = --params platform.yaml sim.yaml
#   bringup                  = --params platform.yaml robot.yaml
# and a later file's "/**" value wins over an earlier one: an override file
# with its own "/**:" section changes the whole graph. A node-named section
# in a file after this one beats "/**" (ROS applies the "/**" entry before
# the node's own when "/**" came first): do not restate these under a node.
# For the same reason a plain "--ros-args -p name:=value" (filed under "/**")
# loses to a node file's own value: name the node, as bringup does
# ("-p hardware_node:auto_activate:=false").
/**:
  ros__parameters: {}
