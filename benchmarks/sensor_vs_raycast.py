"""How close the project's fast sensor's views are to ray-cast ones, at the same hands and cameras.

Usage: python benchmarks/sensor_vs_raycast.py [--gripper allegro] [--views 40] [--settings 1:4 4:2 4:3:mesh]

For held-out configurations and cameras (0.3-0.7 m, any direction), it renders one view by ray
casting the meshes (:func:`~gripper_cvae.evaluation.pose_table.raycast_clouds`, 320 x 240, 60 degrees,
no noise: the hands and cameras of ``benchmarks/one_view.py --renderer raycast``) and one by the fast sensor's point z-buffer
(:func:`~gripper_cvae.data.sensor.visible_from_camera`) over ``oversample x 512`` evenly spread surface
samples at pixel ``pixel_mm`` (at 0.5 m), for each ``--settings oversample:pixel_mm[:mesh]`` (``mesh``:
the points it sees then cast against the hand's meshes, ``--data.sensor.occlusion mesh``:
:class:`~gripper_cvae.data.depth_camera.MeshOcclusion`). It prints:

* **leaked**: the share of the sensor's visible samples farther than 3 mm from every ray-cast point:
  hidden surface that the z-buffer let through (a camera never sees it);
* **missed**: the share of the ray-cast points farther than the samples' spacing from every visible
  sample: seen surface that the z-buffer hid;
* the visible samples per view, and the ms per batch of 32 views of the view test.
"""

from __future__ import annotations

import argparse
import math
import time

import torch

from gripper_cvae.data.depth_camera import MeshOcclusion
from gripper_cvae.data.held_out import held_out_clouds
from gripper_cvae.data.sensor import Sensor, visible_from_camera
from gripper_cvae.evaluation.pose_table import raycast_clouds
from gripper_cvae.gripper.gripper import load_gripper
from gripper_cvae.transforms import apply_pose


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--gripper", default="allegro")
    parser.add_argument("--views", type=int, default=40)
    parser.add_argument("--settings", nargs="+", default=["1:4", "4:2", "4:3:mesh"])
    args = parser.parse_args()
    torch.set_num_threads(1)
    g = load_gripper(args.gripper, log=lambda *_: None)
    views = raycast_clouds(g, args.views, range_noise_mm=0.0)  # the held-out hands, the cameras, their renders
    joints, poses, truth = views["joints"], views["pose"], views["points"]
    area = sum(float(g.meshes[n].area) for n in g.cloud_links)
    fov = Sensor().fov_degrees
    print(f"{args.gripper}, {args.views} views; ray-cast: {sum(map(len, truth)) / args.views:.0f} points a view")
    print("| samples | pixel at 0.5 m (mm) | occlusion | visible a view | leaked | missed | view test ms per 32 views |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    occlusion = MeshOcclusion(g)
    frames = g.cloud_frames(joints)
    position = -(poses[:, :3, :3].transpose(1, 2) @ poses[:, :3, 3:])[..., 0]  # each camera in the root frame
    for setting in args.settings:
        parts = setting.split(":")
        oversample, pixel_mm, mesh = int(parts[0]), float(parts[1]), parts[2:] == ["mesh"]
        n = 512 * oversample
        spacing = math.sqrt(area / n)
        root = held_out_clouds(g, joints, "dense", n)
        clouds = apply_pose(poses, root)  # (V, n, 3) camera frame

        def view_test(v):
            seen = visible_from_camera(clouds[v], pixel_mm * 1e-3 / 0.5, Sensor().depth_tolerance_mm * 1e-3, fov)
            return occlusion(root[v], frames[v], position[v], seen) if mesh else seen
        seen = view_test(slice(None))
        start = time.perf_counter()
        for _ in range(5):
            view_test(slice(0, 32))
        ms = (time.perf_counter() - start) / 5 * 1e3
        leaked = missed = 0.0
        for c, s, t in zip(clouds, seen, truth):
            visible = c[s]
            leaked += float((torch.cdist(visible, t).amin(1) > 3e-3).float().mean())
            missed += float((torch.cdist(t[::4], visible).amin(1) > spacing).float().mean())
        v = args.views
        print(f"| {n} | {pixel_mm:g} | {'mesh' if mesh else 'zbuffer'} | {int(seen.sum()) / v:.0f} | {leaked / v:.1%} "
              f"| {missed / v:.1%} | {ms:.1f} |", flush=True)


if __name__ == "__main__":
    main()
