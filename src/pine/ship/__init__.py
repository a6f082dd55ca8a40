"""Ship particulars, mass properties and MMG coefficients (config group ``ship``)."""

from pine.ship.particulars import KNOT, MMGCoefficients, Ship, ShipConfigError, estimate_mass_properties

__all__ = ["KNOT", "Ship", "MMGCoefficients", "ShipConfigError", "estimate_mass_properties"]
