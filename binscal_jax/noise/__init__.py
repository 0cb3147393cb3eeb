"""Noise analysis: Allan deviation and the noise figures fitted to it (`allan`, re-exported
here), and what the control loops see of a base (`base`). NumPy only."""

from . import base as base
from .allan import AllanCurve as AllanCurve
from .allan import NoiseFit as NoiseFit
from .allan import allan_curve as allan_curve
from .allan import allan_figure as allan_figure
from .allan import band_psd as band_psd
from .allan import detect_quantum as detect_quantum
from .allan import fit_curve as fit_curve
from .allan import gauss_markov_avar as gauss_markov_avar
from .allan import gauss_markov_prior as gauss_markov_prior
from .allan import kalibr_yaml as kalibr_yaml
from .allan import noise_report as noise_report
from .allan import nonneg_lstsq as nonneg_lstsq
from .allan import record_needed_s as record_needed_s
from .allan import tau_grid as tau_grid
