"""The built-in simulated vehicle: a multirotor that speaks MAVLink the way PX4 (or ArduPilot) does."""
