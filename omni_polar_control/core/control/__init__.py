"""What every control law shares, and the baseline it is compared with.

Modules
-------
limits
    Output rules: uniform voltage scaling, the soft start's quintic, finite checks.
baseline
    `CartesianPIController`, the Cartesian PI every law is measured against.
"""
