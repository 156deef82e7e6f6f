# The robot description, stated once for every node ("/**": all of them).
# hardware_node (encoder decoding, sim plant), odometry_node (dead reckoning),
# controller_node (the law) and trajectory_node all declare these names, so a
# value measured on the robot and changed here reaches them all alike.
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
#
# "measured" = the paper's robot; "assumed" = a plausible value until the
# robot is identified (omni_polar_control/plants/platform.py explains how the
# motor constants follow from a lifted wheel's alpha and beta).
/**:
  ros__parameters:
    # Geometry [m] (measured).
    robot.wheel_distance_l: 0.23                 # L, centre to wheel contact
    robot.wheel_radius_r: 0.0508                 # R
    # Encoder resolution: counts per wheel turn = 300 x 4 x 20 = 24000.
    robot.encoder.pulses_per_rev: 300            # lines per motor turn (measured)
    robot.encoder.quadrature: 4                  # 4X decoding of the HCTL-2032
    robot.gear_ratio: 20.0                       # motor turns per wheel turn N; assumed:
                                                 # check the gearheads (encoders on the motors)
    # Drives, Eq. 11: the controller's nominal alpha, beta (the adaptive law
    # starts its estimates here; the sim plant uses them unless sim.* is set).
    robot.drive.alpha_nominal: 0.4               # [rad/(s^2 V)]
    robot.drive.beta_nominal: 0.4                # [1/s]
    # Physical platform: all assumed until identified.
    robot.body_mass_kg: 12.0                     # assumed
    robot.yaw_inertia_kg_m2: 0.47                # assumed (disc of r = 0.28 m: m r^2 / 2)
    robot.com_offset_m: [0.0, 0.0]               # assumed (x, y) in base_link
    robot.wheel_inertia_kg_m2: 0.04              # assumed, wheel + reflected rotor
    robot.motor.torque_constant_nm_per_a: 0.035  # assumed, k_t (motor side)
    robot.motor.emf_constant_v_s_per_rad: 0.035  # assumed, k_e (motor side)
    robot.motor.armature_resistance_ohm: 43.75   # assumed, R_a
    robot.motor.armature_inductance_h: 0.0       # assumed, L_a neglected
    robot.motor.supply_voltage_v: 24.0           # assumed
    robot.friction.viscous_nm_s_per_rad: 0.0048  # assumed, b at the wheel axle
    robot.friction.coulomb_nm: 0.0192            # assumed, tau_c at the wheel axle
    robot.friction.floor_mu: 0.6                 # assumed, wheel-floor mu
    robot.wheel.roller_length_m: 0.017           # assumed (~12 mm quoted; 17 mm covers the
                                                 # rim: pitch 2 pi R / 20 = 16 mm)
    robot.wheel.rollers: 20                      # assumed, passive rollers per wheel
