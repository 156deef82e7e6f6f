# Simulated robot: every node of the graph on the sim backend.
hardware_node:
  ros__parameters:
    backend: sim
    rate_hz: 100.0
    auto_activate: true
    exit_on_error: true
    command_timeout_s: 0.2
    slew_rate_v_per_s: 480.0
    frozen_voltage_v: 6.0
    frozen_cycles: 50
    encoder.pulses_per_rev: 300
    encoder.quadrature: 4
    encoder.gear_ratio: 20.0
    encoder.signs: [1, 1, 1]
    output.mode: bipolar
    output.model_limit_v: 24.0
    output.card_full_scale_v: 10.0
    output.card_min_v: -10.0
    output.card_max_v: 10.0
    output.bits: 14
    sim.alpha: 0.4
    sim.beta: 0.4
    sim.f: [0.3, 0.3, 0.3]
    sim.coulomb_friction: true
    sim.schedule: ""
    sim.initial_pose: [0.01, 0.0, 0.0]
    sim.slip: [0.0, 0.0, 0.0]
    sim.wheel_radius: 0.0508
    sim.wheel_base: 0.23

odometry_node:
  ros__parameters:
    wheel_distance_l: 0.23
    wheel_radius_r: 0.0508
    initial_pose: [0.01, 0.0, 0.0]     # the paper's robot runs start at r = 0.01 m
    polar_origin: [0.0, 0.0]
    counts_per_wheel_rev: 24000.0      # 300 pulses x 4 x gear ratio 20
    slip_fraction: 0.01

trajectory_node:
  ros__parameters:
    rate_hz: 100.0
    start_ramp_s: 2.0                  # start each run from rest (longer for heavy loads)
    scenario: ellipse-robot            # EQUATIONS.md names; "" = curve/mode below
    curve: "0.2 + 0.1*cos(phi)"
    mode: tracking
    phi_rate: 0.2
    autostart: true                    # bringup sets false and starts it when all is up

controller_node:
  ros__parameters:
    controller: adaptive               # kinematic | robust | adaptive | cartesian_pi
    preset: practical                  # paper | practical
    rate_hz: 100.0
    input_timeout_s: 0.1
    wheel_distance_l: 0.23
    wheel_radius_r: 0.0508
