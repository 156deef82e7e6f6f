"""What the excitation's staircase and probes did, as text: the node's log, identify's summary.

The plan (`adaptive.AmplitudeSearch.plan`) goes out as JSON on the latched
``excitation/plan`` topic (std_msgs/String) and is recorded; `parse_plan`
reads it back, `plan_lines` says what was found and used, `shortfalls` which
wheel and direction a bound stopped short of the target band (naming the
bound), `coulomb_from_breakaway` turns the break-away voltages into Coulomb
friction estimates with the fitted drive gains.
"""

import json
import math

from omni_polar_control.core.identification.adaptive import BOUND_OF, Outcome

PLAN_TOPIC = "excitation/plan"


def plan_text(plan):
    """Return ``plan`` (a dict) as the JSON text the topic carries."""
    return json.dumps(plan, sort_keys=True)


def parse_plan(text):
    """Return the plan dict of ``text``, or None for text that is not one."""
    try:
        plan = json.loads(text)
    except (TypeError, ValueError):
        return None
    need = ("breakaway_v", "amplitude_v", "peak_share", "outcome", "target_share")
    return plan if isinstance(plan, dict) and all(k in plan for k in need) else None


def _pair(row, unit, fmt="{:.3g}"):
    return "/".join("-" if v is None else fmt.format(v) for v in row) + f" {unit}"


def plan_lines(plan):
    """Return what the staircase found and the probes chose, one line each."""
    low, high = plan["target_share"]
    lines = [f"excitation staircase and probes ({plan['phase']}): break-away forward/backward "
             + ", ".join(f"wheel {i + 1} {_pair(r, 'V')}" for i, r in
                         enumerate(plan["breakaway_v"]))
             + f" (step {plan['staircase_step_v']:g} V: an upper bound)",
             "  amplitudes used forward/backward " + ", ".join(
                 f"wheel {i + 1} {_pair(r, 'V')}" for i, r in enumerate(plan["amplitude_v"]))
             + "; fastest speed in the last probes " + ", ".join(
                 f"wheel {i + 1} " + _pair([None if v is None else 100 * v for v in r], "%",
                                           "{:.0f}")
                 for i, r in enumerate(plan["peak_share"]))
             + f" of {plan['wheel_speed_limit']:g} rad/s (target {100 * low:.0f}-"
             f"{100 * high:.0f} %)"]
    return lines + [f"WARNING: {s}" for s in shortfalls(plan)]


def shortfalls(plan):
    """Return one sentence per wheel and direction a bound stopped short of the band."""
    out = []
    low, high = plan["target_share"]
    band = f"{100 * low:.0f}-{100 * high:.0f} %"
    for i in range(3):
        for col, way in enumerate(plan.get("directions", ("forward", "backward"))):
            if plan["breakaway_v"][i][col] is None and plan["phase"] not in ("staircase",
                                                                             "rest"):
                out.append(f"wheel {i + 1} {way}: no break-away up to excite.voltage_limit_v "
                           f"({plan['voltage_limit_v']:g} V)")
            outcome = Outcome(plan["outcome"][i][col])
            if outcome in BOUND_OF:
                share = plan["peak_share"][i][col]
                reached = "-" if share is None else f"{100 * share:.0f} %"
                amp = plan["amplitude_v"][i][col]
                out.append(f"wheel {i + 1} {way}: stopped by {BOUND_OF[outcome]} at {amp:.3g} V, "
                           f"reaching {reached} of excite.wheel_speed_limit "
                           f"({plan['wheel_speed_limit']:g} rad/s; target {band})")
    return out


def coulomb_from_breakaway(plan, alpha):
    """Return per wheel the Coulomb friction the break-away implies.

    Parameters
    ----------
    plan : dict
    alpha : sequence of float
        The fitted drive gain of each wheel [rad/(s^2 V)].

    Returns
    -------
    list of dict
        ``breakaway_v`` (the mean of the two directions' [V], None if either is
        missing) and ``fc`` = ``alpha * breakaway_v`` [rad/s^2] (Eq. 11's Coulomb
        term; both upper bounds, to one staircase step).
    """
    out = []
    for i in range(3):
        pair = plan["breakaway_v"][i]
        v = None if any(x is None for x in pair) else 0.5 * (pair[0] + pair[1])
        a = float(alpha[i])
        out.append({"breakaway_v": v, "fc": None if v is None or not math.isfinite(a)
                    else a * v})
    return out


def summary_lines(plan, alpha, fitted_fc):
    """Return identify's summary lines on the staircase and the probes.

    Parameters
    ----------
    plan : dict or None
        None: one line saying none was recorded.
    alpha : sequence of float
        The fitted drive gain of each wheel [rad/(s^2 V)].
    fitted_fc : sequence of float or None
        The fit's Coulomb term of each wheel [rad/s^2] (None or 0: not fitted).
    """
    if plan is None:
        return ["excitation: no excitation/plan in the bag (fixed amplitudes, or an older bag)"]
    lines = plan_lines(plan)
    parts = []
    for i, e in enumerate(coulomb_from_breakaway(plan, alpha)):
        fc = "-" if e["fc"] is None else f"{e['fc']:.3g}"
        fit = fitted_fc[i]
        parts.append(f"wheel {i + 1} {fc} rad/s^2" + (f" (fit {fit:.3g})" if fit else ""))
    lines.insert(1, "  Coulomb friction from the break-away (alpha times the mean of both "
                 "ways): " + ", ".join(parts))
    return lines


def plan_record(plan, alpha):
    """Return the JSON record's ``excitation``: the plan, the Coulomb estimates, the shortfalls."""
    return {**plan, "coulomb_from_breakaway": coulomb_from_breakaway(plan, alpha),
            "shortfalls": shortfalls(plan)}
