"""The ray-casting depth camera (``gripper_cvae.data.depth_camera``): one view as a real camera returns it."""

from __future__ import annotations

import torch

from gripper_cvae.data.depth_camera import DepthCamera
from gripper_cvae.gripper.gripper import load_gripper
from gripper_cvae.transforms import apply_pose


def test_a_view_holds_the_side_facing_the_camera_and_nothing_else(pincer):
    g = load_gripper(pincer, log=lambda *_: None)
    camera = DepthCamera(g, width=96, height=72, range_noise_mm=0.0)
    q = torch.tensor([0.3, -0.2, 0.1])
    generator = torch.Generator().manual_seed(0)
    sides = []
    for direction in ([0.0, 0.0, 1.0], [0.0, 0.0, -1.0]):
        pose = camera.look_at(q, torch.tensor(direction), 0.4, generator)
        view = camera.render(q, pose)
        points = view["points"]
        assert len(points) > 50 and bool(view["hand"].all()) and torch.equal(view["pose"], pose)
        # every point is on the hand's surface (posed into the camera's frame), on a face turned to the camera
        mesh = camera.hand_mesh(q).apply_transform(pose.double().numpy())
        nearest, distance, face = mesh.nearest.on_surface(points.double().numpy())
        assert distance.max() < 1e-5
        facing = (torch.as_tensor(mesh.face_normals[face]) * points.double()).sum(-1)
        assert (facing < 0).float().mean() > 0.99
        sides.append(apply_pose(torch.linalg.inv(pose)[None], points[None])[0])  # back in the root frame
    # the view from above and the view from below see different sides of the hand
    apart = torch.cdist(sides[0], sides[1]).amin(1)
    assert (apart > 2e-3).float().mean() > 0.9


def test_a_scene_labels_the_hand_and_adds_the_object_and_table_with_range_noise(pincer):
    g = load_gripper(pincer, log=lambda *_: None)
    camera = DepthCamera(g, width=96, height=72, range_noise_mm=1.0)
    q = torch.tensor([0.3, -0.2, 0.1])
    generator = torch.Generator().manual_seed(3)
    direction = torch.tensor([0.0, 0.0, 1.0])
    pose = camera.look_at(q, direction, 0.5, generator)
    others = camera.scene_meshes(q, generator, direction=direction, table_half_width=0.3)
    view = camera.render(q, pose, others, generator)
    hand, points = view["hand"], view["points"]
    assert 0 < int(hand.sum()) < len(points) // 2  # the table fills much of the image
    mesh = camera.hand_mesh(q).apply_transform(pose.double().numpy())
    _, distance, _ = mesh.nearest.on_surface(points.double().numpy())
    distance = torch.as_tensor(distance)
    assert distance[hand].median() < 2e-3 and distance[~hand].median() > 5e-3
    # range noise of 1 mm at 0.5 m: the hand's points off its surface by about that
    sigma = distance[hand].pow(2).mean().sqrt()
    assert 0.4e-3 < sigma < 1.6e-3
    # each point names the mesh it lies on: the object's and the table's points are on theirs
    assert torch.equal(view["part"] == 0, hand) and set(view["part"].tolist()) == {0, 1, 2}
    for i, other in enumerate(others, 1):
        on = view["part"] == i
        _, off, _ = other.copy().apply_transform(pose.double().numpy()).nearest.on_surface(points[on].double().numpy())
        assert float(torch.as_tensor(off).median()) < 2e-3


def test_mesh_occlusion_lets_no_hidden_surface_into_a_sensor_view(pincer):
    """``Sensor(occlusion="mesh")``: the hand's points of a view all lie on what a ray-casting camera at the
    same place sees; the point z-buffer's views let hidden surface through."""
    from gripper_cvae.data.sampling import PairSampler, seeded_generator
    from gripper_cvae.data.sensor import Sensor

    g = load_gripper(pincer, log=lambda *_: None)
    camera = DepthCamera(g, width=640, height=480, range_noise_mm=0.0)  # about 1 mm between its rays at 0.5 m
    leaked = {}
    for occlusion in ("zbuffer", "mesh"):
        sensor = Sensor(camera=True, pinhole=True, view=True, occlusion=occlusion, oversample=2, pixel_mm=3.0)
        batch = PairSampler(g, num_points=256, sensor=sensor).sample(12, seeded_generator(0, 8))
        far = []
        for points, q, pose in zip(batch["points"], batch["joints"], batch["pose"]):
            seen = camera.render(q, pose)["points"]
            far.append((torch.cdist(points, seen).amin(1) > 2e-3).float().mean())
        leaked[occlusion] = float(torch.stack(far).mean())
    assert leaked["mesh"] < 0.02 and leaked["zbuffer"] > 3 * leaked["mesh"] + 0.02, leaked
