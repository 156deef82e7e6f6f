"""What every control law shares, and the baseline it is compared with.

Modules
-------
base
    `ControllerBase`: reset, soft start, input and output guards, the two halves of a step.
limits
    Output rules: uniform voltage scaling, the soft start's quintic, finite checks.
baseline
    `CartesianPIController`, the Cartesian PI every law is measured against.
supervisor
    `Supervisor`: which inputs a law step may use, when the controller holds 0 V
    and why, sample-triggered and free-running (the controller node's policy).
states
    What it reads and reports: `ControllerStatus`, `WheelFault`, `InputLimits`, `CycleReport`.
health
    The controller's ``/diagnostics`` status from its cycle reports (`ControllerHealth`).
deafness
    `DeafWatch`: back from a stop of its process, a matched input that stays silent (the
    controller then stops itself once more, the measured remedy).
"""
