# The paper's robot: HCTL-2032 counters on an ICP DAS PIO-D48, a PIO-DA DAC card.
# Run as root or with CAP_SYS_RAWIO (see docs/hardware_notes.md). Loaded after
# config/platform.yaml (the robot description, robot.*, for every node).
#
# Each node's defaults are its parameter table (`ros2 param describe`); this
# file states only what the real robot sets differently. The pio.* wiring
# defaults are the paper's cards (register offsets 0xC0.. of the 8255, 0xE0..
# of the DAC, decimal in ROS parameters); set pio.dio_pci_slot with two
# cards, output.mode: magnitude_direction for speed-input drivers,
# encoder.signs / output.signs for a wheel wired the other way round. The
# controller runs the platform law (its default); the bringup drives the
# hardware's lifecycle (auto_activate false, the default).
hardware_node:
  ros__parameters:
    backend: pio

trajectory_node:
  ros__parameters:
    start_ramp_s: 2.0                  # start each run from rest (longer for heavy loads)
