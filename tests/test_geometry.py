import numpy as np
import pytest

from pipelines.geometry import Intrinsics, backproject, linearize_depth, opengl_projection_matrix, pose_from_blender, project

INTR = Intrinsics(288.6, 288.6, 160.0, 120.0, 320, 240)
POSE = pose_from_blender([0.864, 1.036, 0.873], [1.793, 0.005, 2.331])


def test_thesis_camera_looks_at_the_rack_from_about_1_4_m():
    forward = POSE[:3, 2]
    to_rack = np.array([0.0, 0.0, 0.9]) - POSE[:3, 3]
    angle = np.degrees(np.arccos(forward @ to_rack / np.linalg.norm(to_rack)))
    assert angle < 15
    assert 1.2 < np.linalg.norm(to_rack) < 1.5
    assert abs(np.linalg.det(POSE[:3, :3]) - 1) < 1e-9
    u, v, z = project([[0.0, 0.0, 0.98]], POSE, INTR)[0]
    assert 0 <= u < 320 and 0 <= v < 240 and z > 1.0


def test_image_y_points_down_in_the_world():
    # OpenCV y is down: a point above another projects to a smaller row.
    lo, hi = project([[0, 0, 0.8], [0, 0, 1.2]], POSE, INTR)
    assert hi[1] < lo[1]


def test_projection_matrix_reproduces_the_pinhole_model():
    intr = Intrinsics(300.0, 280.0, 150.0, 130.0, 320, 240)
    near, far = 0.1, 100.0
    proj = opengl_projection_matrix(intr, near, far)
    p = np.array([0.3, -0.2, 2.0])  # OpenCV camera frame
    gl = np.array([p[0], -p[1], -p[2], 1.0])
    clip = proj @ gl
    ndc = clip[:3] / clip[3]
    u = (ndc[0] + 1) / 2 * intr.width
    v = (1 - ndc[1]) / 2 * intr.height
    assert u == pytest.approx(intr.fx * p[0] / p[2] + intr.cx)
    assert v == pytest.approx(intr.fy * p[1] / p[2] + intr.cy)
    d = (ndc[2] + 1) / 2
    assert linearize_depth(d, near, far) == pytest.approx(2.0)
    assert linearize_depth(1.0, near, far) == pytest.approx(far)


def test_backproject_inverts_project():
    depth = np.full((240, 320), 1.7)
    pts = backproject(depth, INTR)
    uvz = project((POSE[:3, :3] @ pts.reshape(-1, 3).T).T + POSE[:3, 3], POSE, INTR)
    v, u = np.mgrid[0:240, 0:320]
    assert np.allclose(uvz[:, 0], u.ravel()) and np.allclose(uvz[:, 1], v.ravel()) and np.allclose(uvz[:, 2], 1.7)


def test_intrinsics_round_trip_through_the_file_attribute_order():
    intr = Intrinsics(288.6, 288.6, 160.0, 120.0, 320, 240)
    back = Intrinsics.from_array(intr.as_array())
    assert back == intr and isinstance(back.width, int)
    with pytest.raises(ValueError, match="6 values; got shape"):
        Intrinsics.from_array([1.0, 2.0, 3.0])
