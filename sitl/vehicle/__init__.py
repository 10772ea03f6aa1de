"""The built-in simulated vehicle: a multirotor that speaks MAVLink the way PX4 (or ArduPilot) does.

Use :class:`SimulatedVehicle`; :class:`VehicleParams` holds the airframe and the PX4-like limits.
pymavlink loads only when a MAVLink link is opened.
"""

from sitl.vehicle.errors import VehicleConfigError, VehicleError, VehicleStateError
from sitl.vehicle.params import VehicleParams
from sitl.vehicle.vehicle import SimulatedVehicle

__all__ = ["SimulatedVehicle", "VehicleParams", "VehicleError", "VehicleConfigError",
           "VehicleStateError"]
