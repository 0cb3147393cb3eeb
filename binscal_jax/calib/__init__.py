"""The calibration methods: input checks (`checks`), the motion detector and the sensor
class (`stationarity`), what an unknown heading does to a static estimate (`heading`), the
control-rate method of the paper (`calibrate`), the static average (`average`) and the
traditional Schuler fit (`traditional`), and whether reported 1-sigmas hold on repeated
records (`consistency`)."""

from ..lazy import attach

__getattr__, __dir__, __all__ = attach(
    __name__,
    ["average", "calibrate", "checks", "consistency", "heading", "stationarity", "traditional"],
    {"calibrate_control": "calibrate", "ControlResult": "calibrate"},
)
