"""The window read-out's error under the state-space model of the record (`statespace`).

The paper's read-out is the mean of the control rates omega_c_n = K y_k (eq. (9): K the
`analytic.control_matrix` of the gains, y_k the computed velocity and attitude against the
reference) over the samples k0 <= k < n_ctrl of a control run that starts at the end of
leveling. Under the model fitted to the record, y_k = H x_k + v_k and
x_{k+1} = Z x_k + B_fb y_k + w_k, so the window mean is a linear functional of the model's
states and noises: its covariance follows exactly from the closed loop
x_{k+1} = (Z + B_fb H) x_k + B_fb v_k + w_k, propagated with the running sum of K y_k as an
augmented state (`analytic.binary_power`: two time-invariant segments, before and after k0).

What is noise here and what is not: the constant drifts and accelerometer errors only shift
the mean (the transient correction `calibrate.window_transient` and the effective bias take
them); everything the model holds as random is in the covariance: the gyros' and
accelerometers' white noise, the quantization (white measurement noise on the computed
states: the increments' rounding r_k - r_(k-1)), the base's tilt, yaw and vibration, and a
stated bias wander (against the constant bias). The control run's start is random too: it
starts from the levelled reference, the mean attitude over leveling, so its initial errors
are the base's tilt since that mean, its yaw since the record's start, the vibration
velocity at the start (the computed velocity is reset to zero) and what the accelerometers'
noise and the vibration left in the leveling mean. These follow from the same
Gauss-Markov processes run over the leveling.
"""

import equinox as eqx
import numpy as np

from .._types import host_f64
from ..nav import earth
from . import analytic, statespace

# Indices of the model's states (`statespace` module docstring): the errors dV, Phi, the
# base's tilt and yaw theta, its vibration velocity w, and the wander b (when stated).
_ERRORS = np.r_[0:5]
_THETA = np.r_[10:13]
_VIB = np.r_[13:15]
_WANDER = np.r_[statespace.N_STATES : statespace.N_STATES + 3]
_ROCK = statespace.ROCK


@eqx.filter_jit
def _matrices(params, lat, alt, gains, dt, c_nb, wander):
    return statespace.matrices(params, lat, alt, gains, dt, c_nb, wander)


def unscaled_matrices(params, lat, alt, gains, dt, c_nb, wander=None):
    """(Z, B_fb, Q, H, R) of `statespace.matrices` in SI units (NumPy)."""
    Zs, Bs, Qs, Hs, Rs = (
        np.asarray(a) for a in _matrices(params, lat, alt, gains, dt, c_nb, wander)
    )
    s = statespace.state_scales(wander)
    sm = statespace.MEASUREMENT_SCALE
    return (
        Zs * s[:, None] / s[None, :],
        Bs * s[:, None] / sm[None, :],
        Qs * np.outer(s, s),
        Hs * sm[:, None] / s[None, :],
        Rs * np.outer(sm, sm),
    )


def _leveling(Z, Q, n_align, nw, rock_cov):
    """Covariance at the end of leveling of g = (theta (3), w (2), b (nw), rock (6), sum of
    the tilt theta_E,N + rock_E,N over the leveling samples (2), w at the leveling's start
    (2)), from theta = 0 at the record's start (the reference heading is the base's at that
    instant; the tilt is referred to the leveling mean below) and w, b, the rocking
    stationary (rock_cov (6, 6): the oscillators' stationary covariance)."""
    gm = np.r_[_THETA, _VIB, _WANDER[:nw], _ROCK]
    m = gm.size
    ir = 5 + nw + np.r_[0, 2]  # rock_E, rock_N in g
    D, Qg = Z[np.ix_(gm, gm)], Q[np.ix_(gm, gm)]
    T = np.eye(m + 4)
    T[:m, :m] = D
    T[m : m + 2, 0:2] = np.eye(2)  # sum_(k+1) = sum_k + theta_k + rock_k
    T[m : m + 2, ir] += np.eye(2)
    N = np.zeros_like(T)
    N[:m, :m] = Qg
    P0 = np.zeros_like(T)
    d = np.diag(D)[3 : 5 + nw]
    stat = np.diag(Qg)[3 : 5 + nw] / (1.0 - d**2)  # w, b stationary
    P0[3 : 5 + nw, 3 : 5 + nw] = np.diag(stat)
    P0[5 + nw : m, 5 + nw : m] = rock_cov
    P0[m + 2 :, m + 2 :] = np.diag(stat[:2])  # w at the start, = w there
    P0[3:5, m + 2 :] = P0[m + 2 :, 3:5] = np.diag(stat[:2])
    F, S = analytic.binary_power(T, np.asarray(n_align), analytic.MAX_WINDOW_BITS, N)
    return F @ P0 @ F.T + S


def window_covariance(params, lat, alt, gains, dt, c_nb, *, n_align, k0, n_ctrl, wander=None):
    """Covariance of the window mean of omega_c_n over k0 <= k < n_ctrl [(rad/s)^2] (3, 3,
    navigation axes), the control run starting after n_align samples of leveling, under the
    model of `statespace` at `params` (module docstring). NumPy, no compilation beyond the
    model's matrices.

    The control run's states: dV, Phi, theta, w, b of the model and the reference's tilt c
    (E, N) in the base's coordinates (the leveling mean of theta, the vibration's and the
    accelerometer noise's part of it), constant, so that the computed attitude against the
    reference is Phi + theta - c.

    **Arguments:** params: `statespace.Params`; lat [rad], alt [m]; gains; dt [s]; c_nb the
    bench attitude; n_align, k0, n_ctrl: sample counts; wander: `statespace.Wander` or None.
    """
    wander = wander if statespace.has_wander(wander) else None
    Z, B, Q, H, R = unscaled_matrices(params, lat, alt, gains, dt, c_nb, wander)
    nw = Z.shape[0] - statespace.N_STATES
    st = np.r_[_ERRORS, _THETA, _VIB, _WANDER[:nw], _ROCK]
    ns = st.size + 2  # + the reference's tilt c (E, N)
    ic = np.r_[ns - 2, ns - 1]
    # the levelled start, from g = (theta, w, b, sum of theta_EN, w0) at the leveling's end
    pa = params.axes()
    rock_cov = np.zeros((6, 6))
    for i in range(3):
        rock_cov[2 * i : 2 * i + 2, 2 * i : 2 * i + 2] = statespace.rock_stationary(
            float(pa.sigma_rock[i]), float(pa.rock_freq[i])
        )
    Pg = _leveling(Z, Q, n_align, nw, rock_cov)
    m = 11 + nw
    ir = 5 + nw + np.r_[0, 2, 4]  # rock_E, rock_N, rock_U in g
    g = float(earth.gravity(lat, alt))
    t_al = n_align * dt
    J = np.zeros((ns, Pg.shape[0]))
    J[5 : 5 + m, 0:m] = np.eye(m)  # theta, w, b carried on
    # c: the leveling mean of theta, and the attitude error the vibration's change over
    # leveling leaves in the accelerometers' mean (a = dw / T; with dV_E' = -g Phi_N and
    # dV_N' = g Phi_E of `analytic.error_model`: Phi_E = -a_N / g, Phi_N = a_E / g)
    J[ic[0], m], J[ic[1], m + 1] = 1.0 / n_align, 1.0 / n_align
    J[ic[0], 4], J[ic[0], m + 3] = -1.0 / (g * t_al), 1.0 / (g * t_al)
    J[ic[1], 3], J[ic[1], m + 2] = 1.0 / (g * t_al), -1.0 / (g * t_al)
    J[0:2, 3:5] = -np.eye(2)  # dV = -w: the computed velocity starts at zero
    J[2:4] = J[ic]  # Phi_EN = c - theta_EN: the computed attitude starts at the reference
    J[2:4, 0:2] -= np.eye(2)
    J[2:4, ir[:2]] -= np.eye(2)  # and the rocking's displacement at the start
    J[4, 2] = -1.0  # Phi_U = -theta_U: the reference heading is the base's at the start
    J[4, ir[2]] = -1.0  # (the rocking is about the reference heading)
    P0 = J @ Pg @ J.T
    # the measurement noise at the start: the computed state is reset to the reference while
    # the base's sub-sample motion (or the counts' residue) has its own value, so the
    # errors start off by one draw of v (independent of the run's own v_k)
    P0[:5, :5] += R
    # the accelerometers' white noise in the leveling mean: into c and so into Phi_EN
    n_a = float(np.mean(np.atleast_1d(np.asarray(params.n_a))))
    for i, j in ((2, ic[0]), (3, ic[1])):
        P0[np.ix_([i, j], [i, j])] += n_a**2 / (g**2 * t_al)
    A = np.eye(ns)
    A[: ns - 2, : ns - 2] = Z[np.ix_(st, st)]
    Qs = np.zeros((ns, ns))
    Qs[: ns - 2, : ns - 2] = Q[np.ix_(st, st)]
    Bs = np.zeros((ns, 5))
    Bs[: ns - 2] = B[st]
    Hs = np.zeros((5, ns))
    Hs[:, : ns - 2] = H[:, st]
    Hs[2, ic[0]], Hs[3, ic[1]] = -1.0, -1.0
    K = np.asarray(analytic.control_matrix(host_f64(gains), position=False))
    A = A + Bs @ Hs  # the closed loop
    T0, T1 = np.eye(ns + 3), np.eye(ns + 3)
    T0[:ns, :ns] = T1[:ns, :ns] = A
    T1[ns:, :ns] = K @ Hs
    E0 = np.concatenate([Bs, np.zeros((3, 5))])
    E1 = np.concatenate([Bs, K])
    N0, N1 = E0 @ R @ E0.T, E1 @ R @ E1.T
    N0[:ns, :ns] += Qs
    N1[:ns, :ns] += Qs
    Pa = np.zeros((ns + 3, ns + 3))
    Pa[:ns, :ns] = P0
    bits = analytic.MAX_WINDOW_BITS
    F0, S0 = analytic.binary_power(T0, np.asarray(k0), bits, N0)
    Pa = F0 @ Pa @ F0.T + S0
    F1, S1 = analytic.binary_power(T1, np.asarray(n_ctrl - k0), bits, N1)
    Pa = F1 @ Pa @ F1.T + S1
    cov = Pa[ns:, ns:] / float(n_ctrl - k0) ** 2
    return 0.5 * (cov + cov.T)


__all__ = ["window_covariance", "unscaled_matrices"]
