"""What every control law shares, and the baseline it is compared with.

Modules
-------
base
    `ControllerBase`: reset, soft start, input and output guards, the two halves of a step.
limits
    Output rules: uniform voltage scaling, the soft start's quintic, finite checks.
baseline
    `CartesianPIController`, the Cartesian PI every law is measured against.
"""
