"""The viewer (viser page) and the Rerun recording: scene state, a real headless browser, ``.rrd`` round trip."""

from __future__ import annotations

import os
import shutil
import socket
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
import torch

from gripper_cvae import GripperError, load_gripper
from gripper_cvae.cli.main import main
from gripper_cvae.data.cloud_files import Frame, resample
from gripper_cvae.data.point_clouds import OWN_SEED
from gripper_cvae.data.sampling import PairSampler, seeded_generator
from gripper_cvae.data.sensor import Sensor
from gripper_cvae.gripper.collision import SelfCollision
from gripper_cvae.gripper.registry import discover
from gripper_cvae.inference import Predictor
from gripper_cvae.model import GripperCVAE, load_model, pretrained_checkpoint
from gripper_cvae.viewer import Clouds, Viewer, read_recording, write_recording
from gripper_cvae.viewer.hand import HAND_COLOUR, link_poses
from tests.helpers import pincer_urdf, write_bag

TINY = dict(point_widths=(16, 32), joint_widths=(32,), decoder_widths=(64,), latent_dim=4, num_points=64)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def pincer_model(pincer):
    torch.manual_seed(0)
    return Predictor(GripperCVAE(str(pincer), **TINY).eval())


def pincer_clouds(predictor, n=3):
    batch = PairSampler(predictor.model.gripper, num_points=64).sample(n, seeded_generator(0, 9))
    return batch["points"], batch["joints"]


def test_the_explorer_poses_the_hand_by_fk_and_reports_self_collision():
    g = load_gripper("allegro", log=lambda *_: None)
    viewer = Viewer(g, port=free_port())
    try:
        assert "**collision-free**" in viewer.status.content
        # a configuration the collision filter rejects: the page says which pair, and moves the hand there
        q = PairSampler(g).uniform_joints(2000, seeded_generator(0, 1))
        colliding = q[~SelfCollision(g).free(g.keypoints_of(q))][0]
        viewer.set_joints(colliding)
        kp = g.keypoints_of(colliding[None])
        c = SelfCollision(g)
        a, b = c.pairs[(c.distances(kp)[0] < c.delta).nonzero()[0, 0]].tolist()
        assert "**self-collision**" in viewer.status.content
        assert f"{g.cloud_links[a]} - {g.cloud_links[b]}" in viewer.status.content
        wxyz, position = link_poses(g, colliding)
        for handle, w, p in zip(viewer.hand.links, wxyz, position):
            assert np.allclose(handle.position, p, atol=1e-6) and np.allclose(handle.wxyz, w, atol=1e-6)
        frames = g.cloud_frames(colliding[None])[0]
        assert np.allclose(position, frames[:, :, 3].numpy(), atol=1e-6)  # the mesh origin is the link frame's
    finally:
        viewer.server.stop()


def test_the_cloud_page_starts_at_each_answer_and_colours_points_by_distance(pincer_model):
    points, joints = pincer_clouds(pincer_model)
    viewer = Viewer(pincer_model.model.gripper, pincer_model, Clouds.of(points, joints), port=free_port())
    try:
        assert torch.allclose(viewer.joints(), pincer_model.predict(points[:1]).joints[0], atol=1e-4)  # the answer
        viewer.answer.value = "refined"
        assert torch.allclose(viewer.joints(), pincer_model.predict(points[:1], refine=8).joints[0], atol=1e-4)
        viewer.answer.value = "best of K, chosen without ground truth"
        chosen = pincer_model.predict(points[:1], 16, seeded_generator(OWN_SEED, 0), select=True).joints[0]
        assert torch.allclose(viewer.joints(), chosen, atol=1e-4)
        viewer.answer.value = "ground truth"
        assert torch.allclose(viewer.joints(), joints[0], atol=1e-4)
        # at the true joints the points lie on the hand's surface: nearly all green, within 3 mm
        assert "distance to the shown hand's surface: median" in viewer.status.content
        def mm(text):  # the 90% quantile of the point distances the page states
            return float(viewer.status.content.split(text)[1].split(" mm")[0])
        near = mm("90% under ")
        assert near < 3.0
        viewer.index.value = 2
        assert torch.allclose(viewer.joints(), joints[2], atol=1e-4)
        lower, upper = (torch.tensor([getattr(s, end) for s in viewer.sliders]) for end in ("min", "max"))
        viewer.set_joints(torch.where(joints[2] > (lower + upper) / 2, lower, upper))  # far from the truth
        assert mm("90% under ") > near + 5
    finally:
        viewer.server.stop()
    # a second source with fewer points than the model's 64, picked in the file dropdown
    sources = {**Clouds.of(points, joints, "c.npy").sources, "d.ply": [Frame(points[0, :40], "d.ply", None, 2)]}
    viewer = Viewer(pincer_model.model.gripper, pincer_model, Clouds(sources, joints), port=free_port())
    try:
        viewer.file.value = "d.ply"
        assert viewer.index.disabled and "**d.ply**: 40 points, 2 non-finite dropped" in viewer.status.content
        expected = pincer_model.predict(resample(points[0, :40], 64, seed=0)[None]).joints[0]
        assert torch.allclose(viewer.joints(), expected, atol=1e-4)
    finally:
        viewer.server.stop()
    with pytest.raises(GripperError, match="joints file has 2 configurations for 3 clouds"):
        Clouds.of(points, joints[:2])


@pytest.mark.parametrize("name", sorted(discover()))
def test_the_explorer_opens_for_every_built_in_gripper(name):
    viewer = Viewer(load_gripper(name, log=lambda *_: None), port=free_port())
    try:
        assert len(viewer.sliders) == viewer.gripper.num_joints and "collision" in viewer.status.content
    finally:
        viewer.server.stop()


def test_the_explorer_opens_for_a_folder_made_by_grippers_new(tmp_path):
    (tmp_path / "hand.urdf").write_text(pincer_urdf())
    assert main(["grippers", "new", str(tmp_path / "hand"), "--urdf", str(tmp_path / "hand.urdf")]) == 0
    viewer = Viewer(load_gripper(tmp_path / "hand", log=lambda *_: None), port=free_port())
    try:
        assert [s.label for s in viewer.sliders] == ["left_base", "left_tip", "right_base"]
    finally:
        viewer.server.stop()


def test_a_recording_holds_every_cloud_and_its_predicted_hand(pincer_model, tmp_path):
    points, _ = pincer_clouds(pincer_model)
    frames = [Frame(p, f"c[{i}]", 1.7e9 + i) for i, p in enumerate(points)]
    assert write_recording(pincer_model, frames, tmp_path / "r.rrd") == 3
    found = read_recording(tmp_path / "r.rrd")
    g = pincer_model.model.gripper
    assert {"/cloud", *(f"/hand/{ln}" for ln in g.cloud_links), *(f"/joints/{n}" for n in g.joint_names)} <= set(found)
    clouds = [b for b in found["/cloud"] if "Points3D:positions" in b.schema.names]
    logged = np.concatenate([np.stack(b.column("Points3D:positions").to_pylist()[i])
                             for b in clouds for i in range(b.num_rows)])
    assert np.allclose(logged.reshape(3, 64, 3), points.numpy(), atol=1e-6)
    frames = [b.column("cloud").to_pylist() for b in clouds]
    assert sorted(x for f in frames for x in f) == [0, 1, 2]
    q = pincer_model.predict(points).joints
    scalars = [b for b in found[f"/joints/{g.joint_names[0]}"] if "cloud" in b.schema.names]
    values = [v for b in scalars for v in b.column(b.schema.names[-1]).to_pylist()]
    assert np.allclose(np.ravel(values), q[:, 0].numpy(), atol=1e-6)


@pytest.fixture(scope="module")
def camera_clouds():
    """The shipped Allegro pair that reads any frame (docs/pretrained.md) and two complete clouds in a camera's
    frame 0.3-0.7 m from the hand, turned at random: the root frame lies far from where the hand is seen."""
    predictor = Predictor(load_model(pretrained_checkpoint("allegro", "dense", "any")),
                          joint_model=load_model(pretrained_checkpoint("allegro", "dense")))
    batch = PairSampler(predictor.model.gripper, num_points=512, sensor=Sensor(camera=True)).sample(
        2, seeded_generator(0, 21))
    return predictor, batch["points"]


def near_the_cloud(positions: np.ndarray, cloud: torch.Tensor) -> float:
    """The largest distance (metres) of the hand's link origins from the cloud's nearest point."""
    return float(torch.cdist(torch.as_tensor(positions, dtype=torch.float32), cloud).min(1).values.max())


def test_view_draws_the_hand_of_an_any_frame_answer_at_its_pose(camera_clouds):
    predictor, points = camera_clouds
    g = predictor.model.gripper
    viewer = Viewer(g, predictor, Clouds.of(points), port=free_port())
    try:
        drawn = np.stack([link.position for link in viewer.hand.links])
        # each link of the drawn hand touches the cloud; in the root frame it would be tens of centimetres away
        assert near_the_cloud(drawn, points[0]) < 0.03
        answer = predictor.predict(points[:1])
        assert near_the_cloud(g.cloud_frames(answer.joints)[0, :, :, 3].numpy(), points[0]) > 0.2
        assert torch.allclose(viewer.pose, answer.pose[0], atol=1e-5)
        assert np.allclose(drawn, answer.link_frames(g)[:, :, 3].numpy(), atol=1e-4)
        median = float(viewer.status.content.split("median ")[1].split(" mm")[0])
        assert median < 10.0  # the points lie on the drawn hand (drawn in the root frame: hundreds of mm)
        viewer.answer.value = "refined"  # refinement moves the pose too, and the hand with it
        refined = predictor.predict(points[:1], refine=8)
        assert torch.allclose(viewer.pose, refined.pose[0], atol=1e-5)
    finally:
        viewer.server.stop()


def test_a_recording_of_an_any_frame_model_holds_the_hand_at_its_pose(camera_clouds, tmp_path):
    predictor, points = camera_clouds
    g = predictor.model.gripper
    write_recording(predictor, [Frame(p, f"c[{i}]", None) for i, p in enumerate(points)], tmp_path / "r.rrd")
    found = read_recording(tmp_path / "r.rrd")
    for link_index, ln in enumerate(g.cloud_links[:4]):
        batches = [b for b in found[f"/hand/{ln}"] if "Transform3D:translation" in b.schema.names and
                   "cloud" in b.schema.names]
        logged = np.array([t for b in batches for t in b.column("Transform3D:translation").to_pylist()]).reshape(-1, 3)
        assert all(near_the_cloud(logged[i:i + 1], points[i]) < 0.03 for i in range(2))  # the link where it is seen
        answer = predictor.predict(points)
        expected = np.stack([answer.link_frames(g, i)[link_index, :, 3].numpy() for i in range(2)])
        assert np.allclose(logged, expected, atol=1e-5)


def test_view_records_a_folder_of_clouds_from_the_command_line(pincer_model, tmp_path, capsys):
    points, _ = pincer_clouds(pincer_model)
    ckpt = tmp_path / "m.ckpt"
    import lightning as L

    trainer = L.Trainer(max_steps=0, logger=False, enable_checkpointing=False, enable_progress_bar=False)
    trainer.strategy.connect(pincer_model.model)
    trainer.save_checkpoint(ckpt)
    (tmp_path / "clouds").mkdir()
    for i in range(2):
        np.save(tmp_path / "clouds" / f"{i}.npy", points[i:i + 1].numpy())
    assert main(["view", str(tmp_path / "clouds"), "--ckpt_path", str(ckpt), "--rerun", str(tmp_path / "o.rrd")]) == 0
    assert "2 clouds with their predicted hands" in capsys.readouterr().out
    assert "/cloud" in read_recording(tmp_path / "o.rrd")
    # a ROS 2 bag: one cloud per PointCloud2 message (any point count), on the bag's own time
    write_bag(tmp_path / "bag", [points[0].numpy(), points[1, :40].numpy()], [1700000000.5, 1700000001.5])
    assert main(["view", str(tmp_path / "bag"), "--ckpt_path", str(ckpt), "--rerun", str(tmp_path / "b.rrd")]) == 0
    clouds = [b for b in read_recording(tmp_path / "b.rrd")["/cloud"] if "time" in b.schema.names]
    times = sorted(t.timestamp() for b in clouds for t in b.column("time").to_pylist())
    assert times == pytest.approx([1700000000.5, 1700000001.5])
    assert main(["view", "--rerun", str(tmp_path / "x.rrd"), "--gripper", "allegro"]) == 2
    assert "--rerun records clouds" in capsys.readouterr().err


# ---- a real browser --------------------------------------------------------------------------
def chromium() -> str:
    """The headless browser; CI (``.ci/run``) installs Debian's ``chromium`` and requires it."""
    found = shutil.which("chromium") or shutil.which("chromium-browser")
    if found is None:
        if os.environ.get("CI"):
            pytest.fail("chromium is not installed (apt-get install chromium); .ci/run installs it")
        pytest.skip("needs chromium (apt-get install chromium); CI runs this test")
    return found


def render_in_browser(viewer: Viewer, folder: Path, height: int = 480, width: int = 640):
    """Open the page in headless chromium (software WebGL) and return ``(render, close)``, where
    ``render()`` is the browser's own drawing of the scene, ``(H, W, 4)`` uint8."""
    proc = subprocess.Popen([chromium(), "--headless=new", "--no-sandbox", "--use-angle=swiftshader",
                             "--enable-unsafe-swiftshader", f"--user-data-dir={folder}", "--window-size=1000,700",
                             viewer.url], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    start = time.monotonic()
    while not viewer.server.get_clients():
        if time.monotonic() - start > 90 or proc.poll() is not None:
            proc.kill()
            pytest.fail("the browser did not connect to the viewer within 90 s")
        time.sleep(0.2)
    client = next(iter(viewer.server.get_clients().values()))
    time.sleep(1.0)  # the camera set on connect reaches the page

    def render(until=lambda image: True, within: float = 90.0) -> np.ndarray:
        """The first render for which ``until(render)`` holds, polled: on a loaded machine the scene's
        meshes and a slider's move reach the page's canvas seconds after the server sends them."""
        deadline = time.monotonic() + within
        while True:
            image = client.get_render(height, width, transport_format="png", timeout=60)
            if until(image) or time.monotonic() > deadline:
                return image
            time.sleep(0.5)

    def close() -> None:
        proc.kill()
        proc.wait()
    return render, close


def on_white(image: np.ndarray) -> np.ndarray:
    """An RGBA render over a white page, ``(H, W, 3)`` uint8."""
    alpha = image[..., 3:4] / 255.0
    return (image[..., :3] * alpha + 255 * (1 - alpha)).astype(np.uint8)


def save_screenshot(image: np.ndarray, path: Path) -> None:
    from PIL import Image

    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(on_white(image)).save(path)


def blue_of(image: np.ndarray) -> np.ndarray:
    """Pixels of the hand's meshes (HAND_COLOUR, shaded), ``(H, W)`` bool."""
    rgb = image[..., :3].astype(int)
    return (image[..., 3] > 0) & (rgb[..., 2] > rgb[..., 0] + 30)


def coloured_of(image: np.ndarray) -> np.ndarray:
    """Pixels of the cloud's green / red distance colours, ``(H, W)`` bool."""
    rgb = image[..., :3].astype(int)
    return (image[..., 3] > 0) & (np.abs(rgb[..., 1] - rgb[..., 0]) > 40)


def test_a_headless_browser_draws_the_hand_and_a_slider_moves_it(tmp_path):
    """The README's screenshot is this test's render: GRIPPER_CVAE_SCREENSHOT=docs/viewer.png writes it there."""
    from gripper_cvae.model import load_model, pretrained_checkpoint

    predictor = Predictor(load_model(pretrained_checkpoint("allegro", "dense")))
    g = predictor.model.gripper
    batch = PairSampler(g).sample(2, seeded_generator(0, 3))
    viewer = Viewer(g, predictor, Clouds.of(batch["points"], batch["joints"]), port=free_port())
    render, close = render_in_browser(viewer, tmp_path / "chromium")
    try:
        before = render(until=lambda image: blue_of(image).sum() > 2000 and coloured_of(image).sum() > 200)
        assert (before[..., 3] > 0).mean() > 0.02, "the 3D canvas is blank"
        assert HAND_COLOUR[2] > HAND_COLOUR[0] + 30 and blue_of(before).sum() > 2000, "no hand in the render"
        assert coloured_of(before).sum() > 200, "no distance-coloured points in the render"
        shot = Path(os.environ.get("GRIPPER_CVAE_SCREENSHOT", tmp_path / "viewer.png"))
        save_screenshot(before, shot)
        k = g.kinematics
        bend = int(torch.argmax(k.upper - k.lower))
        viewer.sliders[bend].value = float(k.upper[bend] if viewer.sliders[bend].value < 0 else k.lower[bend])
        def changed(image):
            return (np.abs(image.astype(int) - before.astype(int)).sum(-1) > 60).mean()
        share = changed(render(until=lambda image: changed(image) > 0.002, within=30.0))
        assert share > 0.002, f"moving a slider changed {share:.2%} of the render"
    finally:
        close()
        viewer.server.stop()


def test_view_serves_the_page_and_prints_its_address(tmp_path):
    import sys
    import urllib.request

    port = free_port()
    proc = subprocess.Popen([sys.executable, "-m", "gripper_cvae", "view", "--gripper", "allegro",
                             "--port", str(port)], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        lines = []
        while not any("viewer at" in line for line in lines):
            line = proc.stdout.readline()
            assert line, "view exited: " + "".join(lines)
            lines.append(line)
        assert f"gripper-cvae: viewer at http://127.0.0.1:{port} (Ctrl+C stops it)" in "".join(lines)
        page = urllib.request.urlopen(f"http://127.0.0.1:{port}", timeout=30).read().decode()
        assert "<html" in page.lower()
    finally:
        proc.terminate()
        proc.wait(timeout=30)


@pytest.mark.parametrize("origin, host, accepted", [
    ("http://evil.example", None, False),                # another site's page in the user's browser
    ("http://evil.example:{port}", "evil.example:{port}", False),  # DNS rebinding: a name that resolves here
    ("http://127.0.0.1:{port}", None, True),             # the viewer's own page
    (None, None, True),                                  # a script, not a browser page
])
def test_the_scene_goes_only_to_the_viewers_own_page(pincer, origin, host, accepted):
    import asyncio

    import viser
    import websockets

    port = free_port()
    viewer = Viewer(load_gripper(pincer, log=lambda *_: None), port=port)

    async def first_message():
        # the URI sets the Host header; the socket goes to 127.0.0.1 whatever the name
        async with websockets.connect(f"ws://{(host or '127.0.0.1:{port}').format(port=port)}", host="127.0.0.1",
                                      port=port, origin=origin and origin.format(port=port),
                                      subprotocols=[f"viser-v{viser.__version__}"], open_timeout=10) as ws:
            return await asyncio.wait_for(ws.recv(), 10)

    try:
        if accepted:
            assert len(asyncio.run(first_message())) > 0  # the scene starts to arrive
        else:
            with pytest.raises(websockets.InvalidStatus, match="403"):
                asyncio.run(first_message())
    finally:
        viewer.server.stop()
