# Simulated robot: every node of the graph on the sim backend. Loaded after
# config/platform.yaml (the robot description, robot.*, for every node).
hardware_node:
  ros__parameters:
    backend: sim
    rate_hz: 100.0
    sync: sample_triggered        # write a command when it answers the newest reading
    auto_activate: true
    exit_on_error: true
    command_timeout_s: 0.2
    slew_rate_v_per_s: 480.0
    frozen_voltage_v: 6.0
    frozen_cycles: 50
    encoder.signs: [1, 1, 1]
    output.mode: bipolar
    output.model_limit_v: 24.0
    output.card_full_scale_v: 10.0
    output.card_min_v: -10.0
    output.card_max_v: 10.0
    output.bits: 14
    # The plant: one rigid body on three motor-driven wheels that can slip, with
    # the robot.* platform of config/platform.yaml (eq11 = the paper's drives;
    # mujoco = the multibody model). sim.f .. sim.slip below are eq11's only.
    sim.plant: rigid_body
    sim.f: [0.3, 0.3, 0.3]
    # Plant truth: sim.alpha, sim.beta, sim.wheel_radius, sim.wheel_base are -1
    # (= the robot description) unless set here to hide the real plant.
    sim.coulomb_friction: true
    sim.schedule: ""
    sim.initial_pose: [0.01, 0.0, 0.0]
    sim.slip: [0.0, 0.0, 0.0]

odometry_node:
  ros__parameters:
    initial_pose: [0.01, 0.0, 0.0]     # the paper's robot runs start at r = 0.01 m
    polar_origin: [0.0, 0.0]
    slip_fraction: 0.01

trajectory_node:
  ros__parameters:
    rate_hz: 100.0
    start_ramp_s: 2.0                  # start each run from rest (longer for heavy loads)
    scenario: ellipse-robot            # docs/theory.md, Scenarios; "" = curve/mode
    curve: "0.2 + 0.1*cos(phi)"
    mode: tracking
    phi_rate: 0.2
    autostart: true                    # bringup sets false and starts it when all is up

controller_node:
  ros__parameters:
    controller: platform               # kinematic | robust | adaptive | cartesian_pi | platform
                                       # platform: the rigid-body law (docs/theory.md,
                                       # "Platform controller"; its gains: platform.*): it beats
                                       # the PI baseline on the coupled plants (docs/results.md);
                                       # adaptive: the paper's Eq. 26 with the practical preset
    preset: practical                  # paper | practical
    rate_hz: 100.0
    sync: sample_triggered             # step on each hardware sample; rate_hz is then a check
    input_timeout_s: 0.1
