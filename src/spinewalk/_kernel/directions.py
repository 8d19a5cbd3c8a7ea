"""The directions in which a guard's zero crossing counts: the generic integrator's codes
(``integrator``), in a module without numba so that the walker's guard table (``layout``) can name
them and load with the package."""

RISING = 1  # from below 0 to at or above it
FALLING = -1  # from above 0 to at or below it
EITHER = 0  # either of the two
LOCKED = 2  # falling, or leaving exactly 0 downwards: a guard that must stay > 0
