"""Whether an identification can be trusted: the held-back data and the intervals decide.

Trusted when all of these hold, else not trusted (the files are written, with
a warning), or refused when the description overlay keeps no row:

- the free-run error on the held-back part of the model whose values are
  written (the lumped one when it gives them, else Eq. 11 per wheel) is at
  most ``max_free_run_pct`` on every wheel (25 % by default);
- every written drive value (each wheel's alpha and beta) and, with stated
  motor constants, the body mass and yaw inertia have a 95 % interval of at
  most ``max_interval_pct`` of the value (25 % by default);
- no value was left out of a file (`overlay.Overlay.left_out`) and no
  wheel's own value would be refused by its row (`overlay.Overlay.flagged`).
"""

import enum
import math
from dataclasses import dataclass, field

import numpy as np

from omni_polar_control.core.identification.stats import Z95, Estimate

MAX_FREE_RUN_PCT = 25.0
MAX_INTERVAL_PCT = 25.0


class Verdict(enum.Enum):
    """The identification's verdict; `exit_code` is the command's exit status."""

    TRUSTED = "trusted"
    NOT_TRUSTED = "not trusted"
    REFUSED = "refused"

    @property
    def exit_code(self):
        """0 trusted, 3 not trusted (files written with a warning), 1 refused."""
        return {Verdict.TRUSTED: 0, Verdict.NOT_TRUSTED: 3, Verdict.REFUSED: 1}[self]


@dataclass
class Judgement:
    """A `Verdict` with the reasons for it and the bounds it was judged on.

    Attributes
    ----------
    verdict : Verdict
    reasons : list of str
        Each failed criterion (empty when trusted).
    max_free_run_pct, max_interval_pct : float
        The bounds [%].
    left_out : int
        Values left out of the files.
    """

    verdict: Verdict
    reasons: list = field(default_factory=list)
    max_free_run_pct: float = MAX_FREE_RUN_PCT
    max_interval_pct: float = MAX_INTERVAL_PCT
    left_out: int = 0

    def to_dict(self):
        """Return the JSON record's ``verdict`` entry."""
        return {"verdict": self.verdict.value, "exit_code": self.verdict.exit_code,
                "reasons": list(self.reasons), "left_out": self.left_out,
                "max_free_run_pct": self.max_free_run_pct,
                "max_interval_pct": self.max_interval_pct}


def refused(reason):
    """Return the `Judgement` of a run nothing could be identified from."""
    return Judgement(Verdict.REFUSED, [reason])


def drive_estimates(result):
    """Return ``[(alpha_i, beta_i)]``: the written per-wheel drive values as `Estimate`.

    From the lumped model (``B_ii``, ``-A_ii`` with their intervals) when it
    gives the values (``result.coupled``), else Eq. 11 per wheel.
    """
    if not result.coupled:
        return [(w.alpha, w.beta) for w in result.wheels]
    lf = result.lumped
    sd = np.sqrt(np.clip(np.diag(lf.cov), 0.0, None)) * Z95
    return [(Estimate(float(lf.b[i, i]), float(sd[9 + 4 * i])),
             Estimate(float(-lf.a[i, i]), float(sd[4 * i]))) for i in range(3)]


def judge(result, overlays, max_free_run_pct=MAX_FREE_RUN_PCT,
          max_interval_pct=MAX_INTERVAL_PCT):
    """Return the `Judgement` of ``result`` and the checked ``overlays`` (description first).

    Parameters
    ----------
    result : IdentificationResult
    overlays : list of Overlay
        The description overlay first: if it keeps no row, the run is refused.
    max_free_run_pct, max_interval_pct : float
        Bounds [%] (see the module docstring).
    """
    reasons = []
    key = "lumped" if result.coupled else "wheels"
    errors = result.quality[key]["free_run_pct"]
    for i, e in enumerate(errors):
        if not (math.isfinite(e) and e <= max_free_run_pct):
            reasons.append(f"wheel {i + 1}: free-run error on the held-back part {e:.0f} % "
                           f"(the {key} model) above {max_free_run_pct:g} %")
    share = max_interval_pct / 100.0
    named = [(f"wheel {i + 1}'s {label}", e) for i, pair in enumerate(drive_estimates(result))
             for label, e in zip(("alpha", "beta"), pair)]
    if result.body is not None:
        named += [("body mass", result.body.body_mass),
                  ("yaw inertia", result.body.yaw_inertia)]
    for label, e in named:
        rel = e.relative
        if not (math.isfinite(rel) and rel <= share):
            reasons.append(f"{label} {e.value:.4g}: 95 % interval +-{100 * rel:.0f} % of the "
                           f"value, above {max_interval_pct:g} %")
    left = 0
    for ov in overlays:
        for row, why in ov.left_out:
            left += 1
            reasons.append(f"{row.name} {row.value!r} left out: {why}")
        reasons += list(ov.flagged)
    if overlays and not overlays[0].rows:
        verdict = Verdict.REFUSED
        reasons.append("no row of the robot description passed the nodes' checks: "
                       "nothing to write")
    else:
        verdict = Verdict.NOT_TRUSTED if reasons else Verdict.TRUSTED
    return Judgement(verdict, reasons, max_free_run_pct, max_interval_pct, left)
