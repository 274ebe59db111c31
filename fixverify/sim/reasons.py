"""The verdict of a verification and the reasons behind it, in order of precedence."""

from __future__ import annotations

import enum

__all__ = ["INCONCLUSIVE_REASONS", "REASON_ORDER", "Reason", "Verdict"]


class Verdict(enum.Enum):
    PASS = "the fixture holds the part"
    FAIL = "the fixture does not hold the part, or the evidence is not trustworthy"
    INCONCLUSIVE = ("the simulator cannot judge this fixture: where a pin stands, the convex "
                    "pieces MuJoCo collides with depart from the part's surface (its limit, not "
                    "the fixture's fault)")

    @property
    def message(self) -> str:
        return self.value


class Reason(enum.Enum):
    """Why the verdict is what it is; each value is its message."""

    OK = "every trial held and every control moved"
    NOT_FORM_CLOSURE = "the plan is not form closure: pushed along its escape wrench the part moves"
    QUALITY_MISMATCH = "the plan's claimed quality does not match the quality of its contacts"
    NOT_SIMULABLE = "a pin's body touches the convex pieces MuJoCo collides with where the part's own surface leaves it room (a piece bridges a pocket or rises beside the contact): the trials would judge the approximation, not the fixture (move the contact: fixverify run and plan --scene-check place a plan's clear of it; or lower --coacd-threshold)"
    BODY_UNJUDGED = "a pin's body was left out of MuJoCo's collisions (the convex pieces bridge the pocket it stands in; the part's own surface clears it), and a trial the part failed had a drift bound loose enough for the part to reach that body first: the simulator cannot tell whether the real pin's body would have stopped it (lower --coacd-threshold)"
    NOT_BUILDABLE = "a locator cannot be built where it is (an edge, a bore, a wall beside it, or its axis off the normal): see the buildable check"
    NOT_LOCATED = "the six locators leave a motion free: they do not determine the part's pose"
    PLACEMENT = "a fixture could not be placed against the collision surface within the gap bound"
    QUALITY_SIM = "MuJoCo's contacts on the collision surface are not form closure (lower --coacd-threshold)"
    RIGID_DRIFT = "under rigid fixtures a wrench within Q moved the part beyond the drift bound"
    CAPPED_SLIP = "under force-capped plungers a wrench that must hold (within Q*F, or 0.95 Q_capped*F along the weakest direction) moved the part beyond the drift bound"
    THRESHOLD = "along the weakest capped direction the part did not slip at 1.05 Q_capped*F: the simulation does not show the force limit, so its evidence is not trustworthy"
    CONTROL_NOT_CAUGHT = "a control that must move did not: the verifier cannot be trusted on this part"
    BOUND_TOO_LOOSE = "a drift bound exceeds 1 % of the part's size (Q_capped from MuJoCo's contacts is tiny): these settings cannot judge whether the part stays put"
    FREE_MOTION = "the surface admits a motion no frictionless contact resists (a body of revolution): no fixture of this kind holds the real part"
    FACETS_ONLY = "the contacts hold the mesh's facets, not the real part: with the normals of the smooth surface the facets stand for, they leave a motion free or nearly so (a round rim's facets stop a turn the real rim does not); locate it on flat faces or in its holes"
    HARDWARE_CONTACT = "in a trial that must hold, the part touched a piece of the built fixture (a support or the plate): it was held by the hardware, not by its pins alone"
    SIM_WARNING = "MuJoCo raised a warning during a trial"
    ACCURACY_MISMATCH = "displacing the locators in MuJoCo moved the part differently from G^-1 dh (or the swapped-G control was not caught): the accuracy figures are not confirmed"

    @property
    def message(self) -> str:
        return self.value


#: The verdict's reason is the first of these that a check reports: what undermines the
#: evidence most comes first. The analytic failures (no form closure, a free motion, a
#: claim that does not add up) are proven without the simulator; after them a contact the
#: collision model cannot reproduce makes every simulated outcome unreliable:
#: INCONCLUSIVE_REASONS give the verdict INCONCLUSIVE, every other reason FAIL.
REASON_ORDER = (
    Reason.QUALITY_MISMATCH, Reason.NOT_FORM_CLOSURE, Reason.FREE_MOTION, Reason.FACETS_ONLY,
    Reason.NOT_SIMULABLE, Reason.BODY_UNJUDGED, Reason.CONTROL_NOT_CAUGHT, Reason.SIM_WARNING, Reason.PLACEMENT, Reason.QUALITY_SIM,
    Reason.NOT_BUILDABLE, Reason.NOT_LOCATED, Reason.BOUND_TOO_LOOSE, Reason.HARDWARE_CONTACT,
    Reason.RIGID_DRIFT,
    Reason.CAPPED_SLIP, Reason.THRESHOLD, Reason.ACCURACY_MISMATCH,
)

#: Reasons that make the verdict INCONCLUSIVE rather than FAIL.
INCONCLUSIVE_REASONS = frozenset({Reason.NOT_SIMULABLE, Reason.BODY_UNJUDGED})
