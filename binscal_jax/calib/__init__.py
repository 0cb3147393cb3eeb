"""The calibration methods: input checks (`checks`), the control-rate method of the paper
(`calibrate`), the static average (`average`) and the traditional Schuler fit
(`traditional`)."""

from ..lazy import attach

__getattr__, __dir__, __all__ = attach(
    __name__,
    ["average", "calibrate", "checks", "traditional"],
    {"calibrate_control": "calibrate", "ControlResult": "calibrate"},
)
