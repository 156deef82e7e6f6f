"""The options of the adaptive law's estimate update (fields of ``ControllerConfig``).

`AdaptationRule` picks the integration of the update law, `Leakage` and
`EstimateWindup` its robust-adaptive modifications; all are implemented in
`omni_polar_control.core.paper.adaptation` and chosen in
`omni_polar_control.core.presets.ControllerConfig`.
"""

import enum


class AdaptationRule(enum.Enum):
    """How the adaptive controller turns the law's rates into new estimates.

    ``GRADIENT`` is Eqs. 33, 34 integrated with explicit Euler. Modified laws
    (leakage, dead zone, normalisation) are added as members and implemented
    in `omni_polar_control.core.paper.adaptation`.
    """

    GRADIENT = "gradient"
    #: Backward (implicit) Euler of the coupling between the estimates and
    #: ``eta``: ``delta = (I + dt^2 Lambda G^T G)^-1 Lambda dt G^T eta`` (see
    #: `omni_polar_control.core.paper.adaptation.discrete_rule`).
    DISCRETE = "discrete"


class Leakage(enum.Enum):
    """Leakage of the estimates towards their nominal values (robust adaptive control).

    ``SIGMA``: ``theta' -= sigma (theta - theta_nominal)``; ``E_MODIFICATION``:
    ``theta' -= sigma |eta| (theta - theta_nominal)``.
    """

    NONE = "none"
    SIGMA = "sigma"
    E_MODIFICATION = "e_modification"


class EstimateWindup(enum.Enum):
    """What the estimates do while the voltage limit acts (with ``anti_windup``).

    ``FREEZE``: rates zeroed while saturated. ``SCALE``: rates multiplied by
    the fraction of ``U`` that was applied (``U_max / max |U_i|``).
    """

    FREEZE = "freeze"
    SCALE = "scale"
