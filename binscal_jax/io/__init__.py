"""Input and output: IMU logs in (`logs`: the contract's columns, units, sidecar, gaps),
passports (`passport`), tuning files (`tuning`), navigation CSV and atomic writes. NumPy
only: `binscal --help` and the log reader import no JAX. The log functions are re-exported
here (`io.read_imu_log`)."""

from . import passport as passport
from . import tuning as tuning
from .logs import ACCEL_UNITS as ACCEL_UNITS
from .logs import ALTITUDE_RANGE_M as ALTITUDE_RANGE_M
from .logs import FORMAT_KEYS as FORMAT_KEYS
from .logs import GYRO_UNITS as GYRO_UNITS
from .logs import INCREMENT_COLUMNS as INCREMENT_COLUMNS
from .logs import NAVIGATION_COLUMNS as NAVIGATION_COLUMNS
from .logs import PITCH_RANGE_DEG as PITCH_RANGE_DEG
from .logs import RATE_COLUMNS as RATE_COLUMNS
from .logs import SIDECAR_KEYS as SIDECAR_KEYS
from .logs import TIME_FMT as TIME_FMT
from .logs import ImuLog as ImuLog
from .logs import check_log_values as check_log_values
from .logs import confirm_units as confirm_units
from .logs import declared_dt as declared_dt
from .logs import deferred_notes as deferred_notes
from .logs import figure_path as figure_path
from .logs import figures_dir as figures_dir
from .logs import imu_log_files as imu_log_files
from .logs import navigation_bytes as navigation_bytes
from .logs import navigation_table as navigation_table
from .logs import parse_columns as parse_columns
from .logs import project_root as project_root
from .logs import read_imu_log as read_imu_log
from .logs import read_navigation as read_navigation
from .logs import sidecar_path as sidecar_path
from .logs import write_bytes_atomic as write_bytes_atomic
from .logs import write_files_atomic as write_files_atomic
from .logs import write_imu_log as write_imu_log
from .logs import write_json_atomic as write_json_atomic
from .logs import write_navigation as write_navigation
