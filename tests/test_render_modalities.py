"""Modality images and label images from hand-made renders."""

import numpy as np
import pytest
import torch

from pc2d.errors import DataError
from pc2d.render.modalities import IGNORE_LABEL, label_image, modality_image, point_features
from pc2d.render.zbuffer import render
from pc2d.views.camera import Camera, look_at, pinhole

W, H = 16, 8
CAM = Camera(pinhole(W, H, 90.0), look_at([0, 0, 0], [1, 0, 0], [0, 0, 1]), W, H)
# two points on one ray (pixel x 10, y 3; the second is nearer) and one alone (pixel x 8, y 4)
POINTS = torch.tensor([[20.0, -6.0, 1.2], [10.0, -3.0, 0.6], [25.0, 0.0, 0.0]])
ARRAYS = {
    "intensity": np.array([0.1, 0.5, 0.9], np.float32),
    "normals": np.array([[0, 0, 1], [-1, 0, 0], [0, 1, 0]], np.float32),
    "rgb": np.array([[255, 0, 0], [0, 255, 0], [0, 0, 255]], np.uint8),
}


@pytest.fixture(scope="module")
def r():
    return render(POINTS, CAM, point_size=1)


def test_intensity_is_grey_of_the_nearest_point(r) -> None:
    img = modality_image(r, "intensity", point_features(ARRAYS, "intensity"))
    assert img.shape == (3, H, W) and img.dtype == torch.float32
    assert img[:, 3, 10].tolist() == [0.5] * 3 and img[:, 4, 8].tolist() == pytest.approx([0.9] * 3)
    assert img.sum().item() == pytest.approx(3 * 1.4)  # everything else is black


def test_depth_encoding(r) -> None:
    img = modality_image(r, "depth", depth_max=50.0)
    assert img[0, 3, 10].item() == pytest.approx(1 - 10 / 50) and img[0, 4, 8].item() == pytest.approx(0.5)
    assert (img[:, 0, 0] == 0).all()


def test_normals_world_and_camera_frame(r) -> None:
    f = point_features(ARRAYS, "normals")
    world = modality_image(r, "normals", f)
    assert world[:, 3, 10].tolist() == [0.0, 0.5, 0.5]  # n = (-1, 0, 0)
    cam = modality_image(r, "normals", f, CAM, normals_frame="camera")
    # world -x faces the camera (looking +x): camera frame n = (0, 0, -1); world +y (left) -> camera -x
    assert cam[:, 3, 10].tolist() == pytest.approx([0.5, 0.5, 0.0])
    assert cam[:, 4, 8].tolist() == pytest.approx([0.0, 0.5, 0.5])
    assert (cam[:, 0, 0] == 0).all()


def test_normals_heading_frame_turns_about_the_vertical_only(r) -> None:
    f = point_features(ARRAYS, "normals")
    head = modality_image(r, "normals", f, CAM, normals_frame="heading")
    # looking +x, the camera's right is world -y: heading x = -y_world, y = +x_world (forward), z = up
    assert head[:, 3, 10].tolist() == pytest.approx([0.5, 0.0, 0.5])  # world -x (facing the camera) -> (0, -1, 0)
    assert head[:, 4, 8].tolist() == pytest.approx([0.0, 0.5, 0.5])  # world +y (left) -> (-1, 0, 0)
    # the same scene turned by 90 degrees about z, seen by the camera turned with it: the same image
    turn = torch.tensor([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    cam = Camera(pinhole(W, H, 90.0), look_at([0, 0, 0], [0, 1, 0], [0, 0, 1]), W, H)
    turned = {"normals": ARRAYS["normals"] @ turn.numpy().T}
    again = modality_image(render(POINTS @ turn.T, cam, point_size=1), "normals",
                           point_features(turned, "normals"), cam, normals_frame="heading")
    assert torch.allclose(again, head, atol=1e-6)
    # a camera looking straight down: ground stays "up", whatever the heading
    down = Camera(pinhole(W, H, 90.0), look_at([0, 0, 10], [0, 0, 0], [1, 0, 0]), W, H)
    flat = render(torch.tensor([[0.0, 0.0, 0.0]]), down, point_size=1)
    img = modality_image(flat, "normals", point_features({"normals": np.array([[0, 0, 1]], np.float32)}, "normals"),
                         down, normals_frame="heading")
    assert img[:, flat.mask].T.tolist() == [pytest.approx([0.5, 0.5, 1.0])]
    with pytest.raises(ValueError, match="heading"):
        modality_image(r, "normals", f, None, normals_frame="heading")


def test_rgb_and_missing_rgb(r) -> None:
    img = modality_image(r, "rgb", point_features(ARRAYS, "rgb"))
    assert img[:, 3, 10].tolist() == [0.0, 1.0, 0.0] and img[:, 4, 8].tolist() == [0.0, 0.0, 1.0]
    with pytest.raises(DataError, match="rgb"):
        point_features({"intensity": ARRAYS["intensity"]}, "rgb")
    with pytest.raises(ValueError, match="unknown modality"):
        point_features(ARRAYS, "colour")


def test_label_image_is_the_class_of_the_nearest_point(r) -> None:
    labels = torch.tensor([3, 7, 9])
    lab = label_image(r, labels)
    assert lab.dtype == torch.int64 and lab[3, 10].item() == 7 and lab[4, 8].item() == 9
    assert (lab == 0).sum().item() == W * H - 2
    ign = label_image(r, labels, empty_value=IGNORE_LABEL)
    assert IGNORE_LABEL == 255 and (ign == 255).sum().item() == W * H - 2 and ign[3, 10].item() == 7
