import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from trailnav.camera import Camera, check_intrinsics
from trailnav.config import CameraConfig
from trailnav.errors import CameraError, ConfigError


def default_camera() -> Camera:
    return Camera.from_config(CameraConfig())


def test_smoke_default_is_d435_like():
    cam = default_camera()
    assert (cam.width, cam.height) == (640, 480)
    assert math.degrees(2 * math.atan(cam.width / 2 / cam.fx)) == pytest.approx(69.0)
    # The horizon sits in the top part of the image: the trail ahead fills the lower image.
    assert 0 < cam.horizon_v() < cam.height / 4


def test_pixel_ground_roundtrip():
    cam = default_camera()
    u = np.array([0.0, 100.0, 319.5, 500.0, 639.0])
    v = np.array([479.0, 300.0, 200.0, 400.0, 479.0])
    pts, ok = cam.pixel_to_ground(u, v)
    assert ok.all()
    uv, ok2 = cam.ground_to_pixel(pts[:, 0], pts[:, 1])
    assert ok2.all()
    np.testing.assert_allclose(uv, np.stack([u, v], 1), atol=1e-6)


def test_centre_column_bottom_row_is_straight_ahead_at_expected_distance():
    cam = default_camera()
    pts, ok = cam.pixel_to_ground([cam.cx], [cam.height - 1])
    # angle below horizontal of the bottom row = pitch + half the vertical field of view
    below = cam.pitch_rad + math.atan((cam.height - 1 - cam.cy) / cam.fy)
    assert pts[0, 1] == pytest.approx(0.0, abs=1e-12)
    assert pts[0, 0] == pytest.approx(cam.forward_offset_m + cam.height_m / math.tan(below))


def test_left_of_image_is_left_of_body():
    cam = default_camera()
    pts, _ = cam.pixel_to_ground([10.0, 630.0], [400.0, 400.0])
    assert pts[0, 1] > 0 > pts[1, 1]  # REP 103: y left


def test_above_horizon_is_invalid():
    cam = default_camera()
    pts, ok = cam.pixel_to_ground([320.0], [0.0])
    assert not ok[0] and np.isnan(pts).all()


def test_homography_matches_projection():
    cam = default_camera()
    H = cam.ground_homography()
    xy = np.array([[1.0, 0.2], [3.0, -1.0], [0.6, 0.0]])
    p = (H @ np.c_[xy, np.ones(3)].T).T
    uv = p[:, :2] / p[:, 2:]
    uv2, _ = cam.ground_to_pixel(xy[:, 0], xy[:, 1])
    np.testing.assert_allclose(uv, uv2, atol=1e-9)


def test_scaled_camera_sees_the_same_ground():
    cam = default_camera()
    small = cam.scaled_to(160, 120)
    # Small pixel (i, j) covers big pixels 4i..4i+3: its centre is big pixel 4i + 1.5.
    i, j = 37.0, 101.0
    pts_big, _ = cam.pixel_to_ground([4 * i + 1.5], [4 * j + 1.5])
    pts_small, _ = small.pixel_to_ground([i], [j])
    np.testing.assert_allclose(pts_big, pts_small, atol=1e-9)


def test_roll_tilts_the_horizon():
    cam = Camera.from_config(CameraConfig(roll_deg=5.0))
    # right side down: the horizon is higher (smaller v) on the right side of the image
    assert cam.horizon_v(cam.width - 1) < cam.horizon_v(0)


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"height_m": float("nan")}, "height_m"),
        ({"height_m": -0.1}, "height_m"),
        ({"hfov_deg": 0.0}, "hfov_deg"),
        ({"hfov_deg": float("nan")}, "hfov_deg"),
        ({"pitch_deg": 95.0}, "pitch_deg"),
        ({"fx_px": -5.0}, "fx_px"),
        ({"width_px": 1}, "width_px"),
    ],
)
def test_exception_impossible_parameters(kwargs, field):
    with pytest.raises(ConfigError, match=f"^{field}: "):
        CameraConfig(**kwargs)


def test_exception_camera_that_sees_no_ground():
    with pytest.raises(CameraError, match="horizon"):
        Camera.from_config(CameraConfig(pitch_deg=-60.0))
    with pytest.raises(CameraError, match="focal"):
        Camera(width=64, height=48, fx=-5.0, fy=50.0, cx=32.0, cy=24.0, height_m=0.3, pitch_rad=0.3)


@pytest.mark.parametrize(
    "intrinsics",
    [
        (640, 480, 615.0, 615.0, 319.5, 239.5),  # RealSense D435 colour
        (1280, 720, 910.0, 911.0, 640.2, 361.7),
        (160, 120, 200.0, 200.0, 79.5, 59.5),
        (1920, 1080, 560.0, 560.0, 960.0, 540.0),  # wide angle, 120 deg
        (640, 480, 3.0, 3.0, 320.0, 240.0),  # a fisheye's 178 deg
    ],
)
def test_real_cameras_calibrations_are_plausible(intrinsics):
    check_intrinsics(*intrinsics)


@pytest.mark.parametrize(
    "intrinsics, field",
    [
        ((160, 120, 1e-9, 1e-9, 79.5, 59.5), "fx"),
        ((160, 120, 1e12, 1e12, 79.5, 59.5), "fx"),
        ((160, 120, 0.0, 200.0, 79.5, 59.5), "fx"),
        ((160, 120, 200.0, 200.0, -1e6, 59.5), "cx"),
        ((160, 120, 200.0, 200.0, 79.5, 130.0), "cy"),
        ((160, 120, 200.0, 50.0, 79.5, 59.5), "fy"),
        ((160, 120, float("nan"), 200.0, 79.5, 59.5), "fx"),
        ((0, 120, 200.0, 200.0, 79.5, 59.5), "width"),
        ((160, 1, 200.0, 200.0, 79.5, 0.0), "height"),
    ],
)
def test_exception_implausible_calibration_names_field_and_range(intrinsics, field):
    with pytest.raises(CameraError, match=f"^{field}: ") as err:
        check_intrinsics(*intrinsics)
    assert "plausible" in str(err.value) or "finite" in str(err.value)


@given(
    u=st.floats(0, 639),
    v=st.floats(150, 479),
    pitch=st.floats(10, 40),
    height=st.floats(0.1, 1.0),
)
def test_property_roundtrip_any_mount(u, v, pitch, height):
    cam = Camera.from_config(CameraConfig(pitch_deg=pitch, height_m=height))
    pts, ok = cam.pixel_to_ground([u], [v])
    if not ok[0]:
        return
    uv, _ = cam.ground_to_pixel(pts[:, 0], pts[:, 1])
    np.testing.assert_allclose(uv[0], [u, v], atol=1e-5)


@pytest.mark.parametrize(
    ("pitch", "roll", "yaw"),
    [(0.35, 0.0, 0.0), (0.2, 0.1, 0.0), (-0.1, -0.2, 0.0), (0.4, 0.05, 0.3)],
)
def test_the_mounting_comes_back_from_a_tf_transform(pitch, roll, yaw) -> None:
    """A TF transform base -> optical frame (as robot_state_publisher sends it) gives back the
    height, pitch, roll and offsets it was built from, and the yaw a caller warns about."""
    from scipy.spatial.transform import Rotation

    from trailnav.camera import mount_from_transform, rotation_body_from_optical

    r_yaw = Rotation.from_euler("z", yaw).as_matrix()
    q = Rotation.from_matrix(r_yaw @ rotation_body_from_optical(pitch, roll)).as_quat()
    pose = mount_from_transform([0.2, 0.01, 0.3], 2.0 * q)  # not normalised: still a rotation
    assert (pose.height_m, pose.forward_m, pose.left_m) == pytest.approx((0.3, 0.2, 0.01))
    assert (pose.pitch_rad, pose.roll_rad, pose.yaw_rad) == pytest.approx((pitch, roll, yaw))


def test_a_degenerate_transform_is_refused_with_the_numbers() -> None:
    from trailnav.camera import mount_from_transform

    with pytest.raises(CameraError, match="finite pose"):
        mount_from_transform([0.0, 0.0, 0.3], [0.0, 0.0, 0.0, 0.0])
    with pytest.raises(CameraError, match="finite pose"):
        mount_from_transform([0.0, float("nan"), 0.3], [0.0, 0.0, 0.0, 1.0])


def test_calibrated_intrinsics_keep_the_mounting() -> None:
    cam = Camera.from_config(CameraConfig())
    cal = cam.with_intrinsics(320, 240, 300.0, 301.0, 160.2, 119.8)
    assert (cal.width, cal.height, cal.fx, cal.fy, cal.cx, cal.cy) == (
        320,
        240,
        300.0,
        301.0,
        160.2,
        119.8,
    )
    assert (cal.height_m, cal.pitch_rad) == (cam.height_m, cam.pitch_rad)


@given(
    st.floats(0.0, 85.0),  # with the roll below, the bottom row sees the ground
    st.floats(-60.0, 60.0),
    st.floats(0.05, 2.0),
    st.floats(-0.5, 0.5),
)
def test_transform_of_mount_reads_back_as_the_mounting(pitch_deg, roll_deg, height_m, fwd_m):
    from trailnav.camera import (
        mount_from_transform,
        quaternion_from_rotation,
        rotation_body_from_optical,
        transform_of_mount,
    )

    pitch, roll = math.radians(pitch_deg), math.radians(roll_deg)
    cam = Camera(160, 120, 100.0, 100.0, 79.5, 59.5, height_m, pitch, roll, fwd_m)
    xyz, q = transform_of_mount(cam)
    assert math.isclose(np.linalg.norm(q), 1.0) and q[3] >= 0.0
    pose = mount_from_transform(xyz, q)
    assert pose.height_m == pytest.approx(height_m) and pose.forward_m == pytest.approx(fwd_m)
    assert pose.left_m == 0.0 and pose.yaw_rad == pytest.approx(0.0, abs=1e-9)
    assert math.degrees(pose.pitch_rad) == pytest.approx(pitch_deg, abs=1e-7)
    assert math.degrees(pose.roll_rad) == pytest.approx(roll_deg, abs=1e-7)
    r = rotation_body_from_optical(pitch, roll)
    assert quaternion_from_rotation(r) == pytest.approx(q)
