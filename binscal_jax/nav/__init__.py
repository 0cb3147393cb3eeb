"""The navigation core: the WGS84 Earth (`earth`, its constants in `wgs84`), rotations and
body frames (`rotations`, `frames`), the sensor error model (`imu`), the strapdown
mechanization in `lax.scan` (`sins`), leveling (`align`) and the control rates of eq. (9)
(`control`)."""

from ..lazy import attach

__getattr__, __dir__, __all__ = attach(
    __name__,
    ["align", "control", "earth", "frames", "imu", "rotations", "sins", "wgs84"],
    {"NavState": "sins", "ImuErrors": "imu", "Gains": "control"},
)
