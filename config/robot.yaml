# The paper's robot: HCTL-2032 counters on an ICP DAS PIO-D48, a PIO-DA DAC card.
# Run as root or with CAP_SYS_RAWIO (see docs/hardware_notes.md). Loaded after
# config/platform.yaml (the robot description, robot.*, for every node).
hardware_node:
  ros__parameters:
    backend: pio
    rate_hz: 100.0
    sync: sample_triggered        # write a command when it answers the newest reading
    auto_activate: false          # bringup drives the lifecycle
    exit_on_error: true
    command_timeout_s: 0.2
    slew_rate_v_per_s: 480.0
    frozen_voltage_v: 6.0
    frozen_cycles: 50
    encoder.signs: [1, 1, 1]      # flip a wheel whose count runs against the model
    encoder.max_wheel_speed: 60.0
    output.mode: bipolar          # or magnitude_direction for speed-input drivers
    output.model_limit_v: 24.0
    output.card_full_scale_v: 10.0
    output.card_min_v: -10.0
    output.card_max_v: 10.0
    output.bits: 14
    output.signs: [1, 1, 1]
    pio.device: /dev/port
    pio.dio_base: 0               # 0: from PCI sysfs (set pio.dio_pci_slot with two cards)
    pio.da_base: 0
    pio.dio_pci_slot: ""
    pio.da_pci_slot: ""
    pio.dio.data_port: 192        # 0xC0: 8255-1 port A
    pio.dio.control_port: 196     # 0xC4: port B (SEL1, SEL2, X/Y, OE per chip)
    pio.dio.aux_port: 200         # 0xC8: port C (RSTX/RSTY per chip, EN1, EN2)
    pio.dio.config_port: 204      # 0xCC: 8255 control word
    pio.dio.wheels: [0, 0, 0, 1, 1, 0]
    pio.da.dal: 240               # 0xF0
    pio.da.dah: 244               # 0xF4
    pio.da.strobe_base: 224       # 0xE0
    pio.da.dout_low: 248          # 0xF8
    pio.da.channels: [0, 1, 2]
    pio.da.direction_bits: [0, 1, 2]

odometry_node:
  ros__parameters:
    initial_pose: [0.01, 0.0, 0.0]     # the paper's robot runs start at r = 0.01 m
    polar_origin: [0.0, 0.0]
    slip_fraction: 0.01
    publish_tf: true                   # odom -> base_link on /tf (tf2_ros: system ROS)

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
