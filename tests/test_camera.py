import math

import numpy as np
import pytest

from text2room.camera import (
    Intrinsics,
    View,
    camera_center,
    invert_pose,
    look_at,
    opencv_to_opengl,
    opengl_to_opencv,
    pose_from_yaw_pitch,
    project,
    unproject,
    yaw_pitch_of,
)


def test_fov_gives_focal_length():
    K = Intrinsics.from_fov(90.0, 512, 512)
    assert K.fx == pytest.approx(256.0)
    assert K.cx == 256.0 and K.cy == 256.0
    assert Intrinsics.from_fov(55.0, 512, 512).fov_deg == pytest.approx(55.0)


@pytest.mark.parametrize("bad", [0.0, 180.0, -5.0])
def test_bad_fov_raises(bad):
    with pytest.raises(ValueError):
        Intrinsics.from_fov(bad)


def test_unproject_project_round_trip():
    rng = np.random.default_rng(0)
    K = Intrinsics.from_fov(55.0, 40, 30)
    E = pose_from_yaw_pitch([0.3, -0.2, 0.5], 37.0, -12.0)
    view = View(K, E)
    depth = rng.uniform(0.5, 4.0, (30, 40))
    pts = unproject(depth, view)
    uv, z = project(pts, view)
    jj, ii = np.meshgrid(np.arange(40) + 0.5, np.arange(30) + 0.5)
    np.testing.assert_allclose(z, depth, atol=1e-9)
    np.testing.assert_allclose(uv[..., 0], jj, atol=1e-9)
    np.testing.assert_allclose(uv[..., 1], ii, atol=1e-9)


def test_look_at_convention():
    E = look_at([1.0, 2.0, 3.0], [1.0, 2.0, 0.0])  # looking along -z
    c2w = invert_pose(E)
    np.testing.assert_allclose(camera_center(E), [1, 2, 3], atol=1e-12)
    np.testing.assert_allclose(c2w[:3, 2], [0, 0, -1], atol=1e-12)  # camera +z = forward
    np.testing.assert_allclose(c2w[:3, 1], [0, -1, 0], atol=1e-12)  # camera +y = down = -world up
    # a point above the centre appears in the upper half of the image (smaller v)
    view = View(Intrinsics.from_fov(60, 64, 64), E)
    uv, z = project(np.array([[1.0, 2.5, 0.0]]), view)
    assert uv[0, 1] < 32 and z[0] == pytest.approx(3.0)


def test_yaw_pitch_round_trip_and_direction():
    E = pose_from_yaw_pitch([0, 0, 0], 0.0, 0.0)
    np.testing.assert_allclose(invert_pose(E)[:3, 2], [0, 0, -1], atol=1e-12)
    E = pose_from_yaw_pitch([0, 0, 0], 90.0, 0.0)  # positive yaw turns left: -z -> -x
    np.testing.assert_allclose(invert_pose(E)[:3, 2], [-1, 0, 0], atol=1e-12)
    for yaw, pitch in [(10, 20), (-170, -40), (95, 60)]:
        y, p = yaw_pitch_of(pose_from_yaw_pitch([1, 2, 3], yaw, pitch))
        assert y == pytest.approx(yaw) and p == pytest.approx(pitch)


def test_opengl_conversion():
    E = pose_from_yaw_pitch([0.5, 0.1, -0.3], 30, 10)
    c2w = invert_pose(E)
    gl = opencv_to_opengl(c2w)
    np.testing.assert_allclose(gl[:3, 2], -c2w[:3, 2])  # OpenGL looks along -z
    np.testing.assert_allclose(gl[:3, 3], c2w[:3, 3])
    np.testing.assert_allclose(opengl_to_opencv(gl), c2w)
    R = c2w[:3, :3]
    assert np.linalg.det(R) == pytest.approx(1.0)
    assert math.isclose(np.linalg.det(gl[:3, :3]), 1.0)


def test_unproject_parts_sum_to_unproject_bit_for_bit():
    """The compiled camera-frame grid plus unproject's own rotation, translated, is unproject's array exactly."""
    from text2room.camera import unproject_parts

    rng = np.random.default_rng(3)
    for w, h, yaw, pitch in ((40, 30, 37.0, -12.0), (2, 2, -121.0, 40.0), (65, 17, 0.0, 0.0)):
        view = View(Intrinsics.from_fov(63.0, w, h), pose_from_yaw_pitch(rng.normal(size=3), yaw, pitch))
        depth = rng.uniform(0.1, 9.0, (h, w)).astype(np.float32)
        rotated, translation = unproject_parts(depth, view)
        assert np.array_equal(rotated + translation, unproject(depth, view))
    with pytest.raises(ValueError, match="does not match the view"):
        unproject_parts(np.ones((3, 3)), view)
