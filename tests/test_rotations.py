"""Rotations: conventions, round trips, exponential at zero."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from binscal_jax.nav import frames
from binscal_jax.nav import rotations as R

angles = st.tuples(
    st.floats(-3.0, 3.0), st.floats(-1.5, 1.5), st.floats(-3.1, 3.1)
)  # roll, pitch (away from the +-90 deg gimbal lock), heading


def test_heading_is_clockwise_from_north_to_forward_axis():
    # heading 90 deg: the forward (y) axis points East
    c = R.dcm_from_euler(0.0, 0.0, np.pi / 2)
    np.testing.assert_allclose(c @ np.array([0.0, 1.0, 0.0]), [1.0, 0.0, 0.0], atol=1e-15)


def test_positive_pitch_raises_the_nose_and_positive_roll_lowers_the_right_side():
    c = R.dcm_from_euler(0.0, 0.1, 0.0)
    assert (c @ np.array([0.0, 1.0, 0.0]))[2] > 0  # nose up
    c = R.dcm_from_euler(0.1, 0.0, 0.0)
    assert (c @ np.array([1.0, 0.0, 0.0]))[2] < 0  # right wing down


@settings(max_examples=50, deadline=None)
@given(angles)
def test_euler_dcm_quaternion_round_trip(rph):
    c = R.dcm_from_euler(*rph)
    np.testing.assert_allclose(R.euler_from_dcm(c), rph, atol=1e-12)
    q = R.quat_from_dcm(c)
    np.testing.assert_allclose(R.dcm_from_quat(q), c, atol=1e-14)
    np.testing.assert_allclose(float(jnp.linalg.norm(q)), 1.0, atol=1e-15)


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(-1.8, 1.8), min_size=3, max_size=3))  # |phi| < pi
def test_exp_log_round_trip_and_series_matches_closed_form(phi):
    phi = np.asarray(phi)
    q = R.quat_from_rotvec(phi)
    np.testing.assert_allclose(R.rotvec_from_quat(q), phi, atol=1e-12)
    if np.linalg.norm(phi) <= 1.0:  # the series' documented range
        np.testing.assert_allclose(R.quat_from_step_rotvec(phi), q, atol=1e-16)


def test_exp_is_finite_with_identity_jacobian_at_zero():
    # d exp(phi)/d phi at 0 is [0; I/2] for the quaternion: finite, not NaN
    for f in (R.quat_from_rotvec, R.quat_from_step_rotvec):
        j = jax.jacfwd(f)(jnp.zeros(3))
        np.testing.assert_allclose(j, np.vstack([np.zeros(3), 0.5 * np.eye(3)]), atol=1e-15)
        jr = jax.jacrev(f)(jnp.zeros(3))
        np.testing.assert_allclose(jr, j, atol=1e-15)
    jl = jax.jacfwd(R.rotvec_from_quat)(jnp.array([1.0, 0.0, 0.0, 0.0]))
    assert np.all(np.isfinite(jl))


def test_small_angle_error_follows_the_paper_convention():
    # C_est = (I - [Phi x]) C_true: a positive Phi_U turns the forward axis towards East,
    # i.e. increases the heading.
    c = R.dcm_from_euler(0.01, -0.02, 0.3)
    phi = np.array([1e-5, -2e-5, 3e-5])
    c_est = (np.eye(3) - np.asarray(R.skew(phi))) @ c
    np.testing.assert_allclose(R.small_angle_error(c_est, c), phi, rtol=1e-4)
    heading_err = R.euler_from_dcm(R.dcm_from_euler(0, 0, 0.3) @ np.eye(3))[2]
    c_up = (np.eye(3) - np.asarray(R.skew(np.array([0, 0, 1e-4])))) @ R.dcm_from_euler(0, 0, 0.3)
    assert float(R.euler_from_dcm(c_up)[2] - heading_err) == pytest.approx(1e-4, rel=1e-6)


@pytest.mark.parametrize("frame", ["FRD", "FLU"])
def test_body_frame_conversions_are_proper_rotations_with_the_right_axes(frame):
    m = R.body_to_rfu(frame)
    np.testing.assert_allclose(m @ m.T, np.eye(3))
    assert np.linalg.det(m) == pytest.approx(1.0)
    # every convention has x forward: the forward unit vector maps to RFU y
    np.testing.assert_allclose(m @ np.array([1.0, 0.0, 0.0]), [0.0, 1.0, 0.0])
    up_in_frame = np.array([0.0, 0.0, -1.0 if frame == "FRD" else 1.0])
    np.testing.assert_allclose(m @ up_in_frame, [0.0, 0.0, 1.0])


@pytest.mark.parametrize("frame", ["RFU", "FRD", "FLU"])
def test_rfu_to_frame_undoes_body_to_rfu_row_by_row(frame):
    # a batch of vectors in the frame's axes, taken to RFU one by one and back in one call
    v = np.random.default_rng(0).normal(size=(5, 3))
    rfu = np.array([R.body_to_rfu(frame) @ x for x in v])
    np.testing.assert_allclose(frames.rfu_to_frame(rfu, frame), v, rtol=0, atol=1e-15)
    # RFU forward (y) is every frame's forward axis (x but in RFU); RFU up is FRD's -z
    fwd = frames.rfu_to_frame([0.0, 1.0, 0.0], frame)
    np.testing.assert_array_equal(fwd, [0.0, 1.0, 0.0] if frame == "RFU" else [1.0, 0.0, 0.0])
    up = frames.rfu_to_frame([0.0, 0.0, 1.0], frame)
    np.testing.assert_array_equal(up, [0.0, 0.0, -1.0 if frame == "FRD" else 1.0])


@given(st.floats(-1e4, 1e4))
def test_wrapped_angles_name_the_same_direction_in_the_sidecars_ranges(a):
    # the same direction (sine and cosine kept), inside (-180, 180] and [0, 360)
    for wrap, lo, hi in ((frames.wrap_deg_180, -180.0, 180.0), (frames.wrap_deg_360, 0.0, 360.0)):
        w = wrap(a)
        assert (lo < w <= hi) if lo < 0 else (lo <= w < hi), (a, w)
        np.testing.assert_allclose(np.cos(np.radians([w, a])), np.cos(np.radians(a)), atol=1e-9)
        np.testing.assert_allclose(np.sin(np.radians([w, a])), np.sin(np.radians(a)), atol=1e-9)


def test_wrapped_angles_at_the_ends_of_their_ranges():
    ends = [frames.wrap_deg_180(a) for a in (180.0, -180.0, 200.0, 540.0)]
    assert ends == [180.0, 180.0, -160.0, 180.0]
    # a tiny negative heading is 0, not the 360 that np.mod rounds it to
    assert [frames.wrap_deg_360(a) for a in (360.0, -1e-20, 720.0, -30.0)] == [0.0, 0.0, 0.0, 330.0]


def test_unknown_body_frame_is_a_clear_error():
    with pytest.raises(ValueError, match="unknown body frame 'NED'"):
        R.body_to_rfu("NED")


def test_component_vectors_do_the_arithmetic_of_arrays():
    # `Parts` is what the batched scan body computes with: every operator, both operand
    # orders, against scalars of every kind and against arrays, equals the array result
    # exactly (elementwise IEEE operations in the same order)
    rng = np.random.default_rng(3)
    a, b = rng.normal(size=3), rng.normal(size=3)
    pa = R.Parts(jnp.asarray(a))
    ja = jnp.asarray(a)
    for o in (2.5, np.float64(-1.5), jnp.float64(0.75), jnp.asarray(b), tuple(b)):
        oa = jnp.asarray(o)
        for got, want in (
            (pa + o, ja + oa), (o + pa, oa + ja), (pa - o, ja - oa), (o - pa, oa - ja),
            (pa * o, ja * oa), (o * pa, oa * ja),
        ):  # fmt: skip
            assert isinstance(got, R.Parts)
            np.testing.assert_array_equal(np.asarray(got), np.asarray(want))
    np.testing.assert_array_equal(np.asarray(-pa), -a)
    # and the component forms of the vector functions are the array forms, stacked
    q = jnp.asarray(rng.normal(size=4))
    q = q / jnp.linalg.norm(q)
    np.testing.assert_array_equal(np.stack(R.dcm_from_quat_t(q)), R.dcm_from_quat(q))
    np.testing.assert_array_equal(
        np.asarray(R.matvec_t(R.dcm_from_quat(q), ja)),
        R.matvec(R.dcm_from_quat(q), ja),
    )
