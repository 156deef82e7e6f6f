# One cycle of the hardware node: counters as read, what they mean, what was applied.
uint32 FAULT_NONE = 0
uint32 FAULT_COUNTER_JUMP = 1        # a count jump larger than the wheel can make in one cycle
uint32 FAULT_COUNTER_FROZEN = 2      # counters frozen while the applied voltage must move the wheel
uint32 FAULT_BACKEND = 4             # the backend raised or stopped answering
uint32 FAULT_COMMAND_TIMEOUT = 8     # no fresh command: 0 V applied
uint32 FAULT_COMMAND_INVALID = 16    # last command refused (non-finite or wrong size): 0 V applied
uint32 FAULT_ESTOP = 32              # latched e-stop: 0 V, commands ignored
uint32 FAULT_OVERRUN = 64            # this cycle started late by more than one period
uint32 FAULT_INACTIVE = 128          # the node is leaving its active state: its last message
uint32 FAULT_BOARD_RESET = 256       # the board came back unconfigured: reconfigured, counters rebased
uint32 FAULT_LINK_LOST = 512         # the board's port went away or fell silent: reconnecting

std_msgs/Header header     # stamp: time the counters were read; frame_id: base_link
uint64 cycle               # the node's cycle count since activation
uint32[3] raw_counts       # counter values exactly as read from the chips (32 bits)
int64[3] counts            # unwrapped accumulated counts since activation (sign-corrected)
float64[3] angle           # [rad] wheel angles, from counts
float64[3] velocity        # [rad/s] wheel speeds, from count differences (filtered if configured)
float64[3] applied_voltage # [V] model voltages on the DAC when this cycle ended
uint32 faults              # bit set of FAULT_*
# Sample clock (see the hardware node): the last command written since the previous
# wheel_states, the reading it answered and how long after that reading it was written.
uint64 answered_cycle      # cycle of the reading it answered; 0 = no command written
float64 answer_latency     # [s] that reading's counter latch -> the outputs set; NaN if none
uint64 missed_samples      # since activation: readings with no answer written within 1.5
                           # periods (the DAC held the last voltage; sample-triggered only)
uint64 stale_commands      # since activation: commands not written because they answered
                           # an older reading than the newest or the one before it
