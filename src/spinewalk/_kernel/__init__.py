"""The compiled kernel (private): plain float arrays in, plain arrays out.

``layout`` names the slots of the packed arrays (``Packed``: the read-only model vector and the
run-state array); ``interrupt`` lets the compiled loop notice Ctrl-C; ``tableau`` and ``integrator`` are a generic DOP853
hybrid integrator that knows nothing of wheels; ``walker``, ``guards`` and ``impact`` are the model's
right-hand side, guards and reset map; ``run`` is the hybrid run loop. The public modules import this
package as ``K`` and use the names re-exported here.
"""

from . import integrator, interrupt
from .guards import crossing, guards, judge
from .impact import half_inertia, impact_map, impact_reset
from .layout import *  # noqa: F403
from .run import observe, simulate_kernel
from .walker import (
                     cable,
                     cable_lengths,
                     cable_tension,
                     elastic_energy,
                     energy,
                     ground_reaction,
                     half_kinematics,
                     mechanics,
                     mechanics_full,
                     point,
                     rhs,
)

hybrid = integrator  # the generic integrator, under the name the analyses use
