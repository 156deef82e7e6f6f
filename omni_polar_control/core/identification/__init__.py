"""Commissioning: identify the drives and the body from one recorded run.

Modules
-------
excitation
    The safe excitation signal on a weak position hold.
excite_mode
    The controller's supervisor running the excitation instead of a law.
fit
    The recording, its checks and the window equations.
models, stats, body
    The fitted models, least squares with intervals, mass and yaw inertia.
free_run
    Free-run validation of the identified models.
result
    `identify`: every model fitted and checked on held-back data.
overlay
    The rows of the two overlays, each checked as the nodes check it.
verdict
    Trusted, not trusted or refused, from the held-back data and the intervals.
output
    The overlay YAMLs, the summary and the JSON record.
"""
