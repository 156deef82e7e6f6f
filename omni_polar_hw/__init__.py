"""omni_polar_hw: the hardware node and its backends (pio, serial, sim)."""
