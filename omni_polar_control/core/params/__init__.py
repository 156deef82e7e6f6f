"""The parameter tables the nodes declare, free of ROS.

Modules
-------
param_table
    `Param`: one row (name, type, default, range, unit, description).
robot_description
    `ROBOT`: the robot description every node declares (``robot.*``).
platform_params
    The controller node's rows of the platform law (``platform.*``).
"""
