"""Each claim kind of a scenario's ``claims:`` list (``drake_energy_ctrl.config.claims``) and the function measuring it."""

from typing import Callable

from drake_energy_ctrl.analysis.metrics.body import min_body_distance
from drake_energy_ctrl.analysis.metrics.robot import energy_bound, freely_movable, joint_limits, simultaneous_activity
from drake_energy_ctrl.analysis.metrics.walls import (
    min_wall_distance,
    return_to_desired,
    reversals,
    sigma_rises,
    tracking_offset,
)
from drake_energy_ctrl.config.claims import (  # noqa: F401  (re-exported: the spec classes' former home)
    CLAIM_SPECS,
    SPEC_OF_KIND,
    ClaimSpec,
    EnergyBound,
    FreelyMovable,
    JointLimits,
    MinBodyDistance,
    MinWallDistance,
    ReturnToDesired,
    Reversals,
    SigmaRises,
    SimultaneousActivity,
    TrackingOffset,
    spec_arguments,
)

#: The function measuring each claim kind; its name is the kind.
CLAIM_FUNCTIONS: dict[type, Callable] = {
    MinWallDistance: min_wall_distance,
    MinBodyDistance: min_body_distance,
    EnergyBound: energy_bound,
    Reversals: reversals,
    ReturnToDesired: return_to_desired,
    TrackingOffset: tracking_offset,
    SigmaRises: sigma_rises,
    JointLimits: joint_limits,
    SimultaneousActivity: simultaneous_activity,
    FreelyMovable: freely_movable,
}
if {cls.kind for cls in CLAIM_SPECS} != {f.__name__ for f in CLAIM_FUNCTIONS.values()} or set(CLAIM_FUNCTIONS) != set(
    CLAIM_SPECS
):
    raise ImportError("config.claims and analysis.metrics disagree on the claim kinds")


def claim_function(spec) -> Callable:
    """The function measuring a spec's claim."""
    return CLAIM_FUNCTIONS[type(spec)]
