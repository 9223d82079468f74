"""SITL bridge: N simulated quadrotors, each a MAVLink 2 autopilot (PX4 or ArduPilot flavour)."""
import swarmctl  # noqa: F401  (first: it versions numba's kernel cache, swarmctl/kernel_cache.py)
from sitl_bridge.spec import AirframeSpec, BridgeOptions, PortSpec, VehicleSpec

__all__ = ["AirframeSpec", "Bridge", "BridgeOptions", "PortSpec", "VehicleSpec"]


def __getattr__(name):   # lazy: importing the specs does not pull the whole runtime
    if name == "Bridge":
        from sitl_bridge.bridge import Bridge
        return Bridge
    raise AttributeError(name)
