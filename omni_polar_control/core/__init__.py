"""The control core: kinematics, the laws, references, identification (numpy, sympy; no ROS).

Layers inside the core, lowest first (``test/test_layers.py`` enforces them; a
module imports its own subpackage or a lower layer, never a higher one, and
subpackages of one layer never import each other):

0. the foundation, modules of this folder: `errors` (the `ValueError`
   subclasses that name their argument), `types` (measurements, references,
   outputs, the state enums), `kinematics` (Eq. 2 and the polar transform T),
   `odometry` (dead reckoning on SE(2)), `sampling` (the sample clock and
   pairing);
1. `control`: what every law shares (the controller base, its limits and soft
   start) and the Cartesian PI baseline;
2. `paper` (the paper's laws, Eqs. 14, 20, 26, and their adaptation),
   `platform` (the same backstepping on the platform's rigid-body model),
   `reference` (curves, user expressions, references, the start ramp, rejoin)
   and `fusion` (an external pose, e.g. motion capture, fused with odometry);
3. `params`: the parameter tables the nodes declare (the robot description,
   the platform law's rows);
4. `identification`: commissioning, from a recorded run to a description;
5. the top, modules of this folder: `presets` (`ControllerConfig` and its
   presets) and `controllers` (`make_controller`, one factory for every law).
"""
