"""``Viewer``: a viser page (a 3D viewer in the browser) for clouds, predicted hands and grippers.

With clouds and a model it shows each cloud in its own frame, the predicted hand posed by the
project's FK at the answered joints and root-frame pose (the identity for a model that reads
clouds in the root frame),
every point coloured by its distance to the predicted surface, a slider per joint starting at
the prediction, the answer to show (z = 0, the best of K samples chosen without ground
truth, refined, the ground truth when given), the K samples' keypoints and the ground-truth
hand. Without clouds it is a gripper explorer: the hand with joint sliders, its three cloud
kinds, its keypoints, its collision spheres and the self-collision state of the current
configuration. Both run the same page; the parts without data are left out.

viser (https://viser.studio) serves the page and keeps the scene on the Python side, so the
page shows what Python set: a slider moved in the browser or through ``Viewer.sliders[j].value``
calls the same update.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from ..data.cloud_files import Frame, resample
from ..data.point_clouds import OWN_SEED, CloudKind, CloudSampler, SurfaceSamples
from ..data.sampling import seeded_generator
from ..errors import GripperError
from ..gripper.collision import SelfCollision
from ..gripper.gripper import Gripper
from ..inference.fitting import SurfaceDistance
from ..inference.answer import Answer
from ..inference.predictor import Predictor
from ..model.pose import apply, canonical
from .hand import HAND_COLOUR, TRUTH_COLOUR, HandMeshes, distance_colours
from .origin import same_origin_only

ANSWERS = ("z = 0", "best of K, chosen without ground truth", "refined", "ground truth")
"""What the hand can show for a cloud (the last only with a joints file)."""

KIND_COLOURS = {CloudKind.DENSE: (230, 120, 40), CloudKind.HANDPRINT: (200, 60, 160), CloudKind.CLUSTER: (40, 40, 40)}


DISPLAY_POINTS = 8192
"""Clouds with more points are drawn (and coloured) through a seeded random subset of this size."""


@dataclass
class Clouds:
    """Clouds to browse, by source: label (a file, or a bag's topic) -> its frames, and optional true
    joints ``(N, J)`` radians, one per frame of the first source."""

    sources: dict[str, list[Frame]]
    joints: torch.Tensor | None = None
    labels: list[str] = field(init=False)

    def __post_init__(self):
        if not self.sources or not any(self.sources.values()):
            raise GripperError("no clouds to show")
        self.labels = list(self.sources)
        first = len(self.sources[self.labels[0]])
        if self.joints is not None and len(self.joints) != first:
            raise GripperError(f"the joints file has {len(self.joints)} configurations for {first} clouds; give "
                               f"one per cloud, in order")

    @classmethod
    def of(cls, points: torch.Tensor, joints: torch.Tensor | None = None, label: str = "clouds") -> Clouds:
        """From ``(N, P, 3)`` metres in memory."""
        return cls({label: [Frame(p, f"{label}[{i}]", None) for i, p in enumerate(points)]}, joints)


class Viewer:
    """The viewer's page, served on ``http://host:port``.

    Args:
        gripper: the gripper drawn.
        predictor: answers for ``clouds`` (needed with them).
        clouds: what to browse; ``None`` makes the page a gripper explorer.
        host, port: where the page is served (localhost by default).
        num_samples, refine_steps: the initial K and refinement steps of the answer widgets.

    Attributes:
        server: the ``viser.ViserServer``.
        sliders: one slider per actuated joint (radians), in the gripper's joint order.
        answer: the dropdown choosing what the hand shows (:data:`ANSWERS`).
        status: the text under the sliders (point distances, or the collision state).
    """

    def __init__(self, gripper: Gripper, predictor: Predictor | None = None, clouds: Clouds | None = None,
                 host: str = "127.0.0.1", port: int = 8080, num_samples: int = 16, refine_steps: int = 8):
        import viser

        if clouds is not None and predictor is None:
            raise GripperError("showing clouds needs a model: pass --ckpt_path, or a gripper that ships one")
        self.gripper, self.predictor, self.clouds = gripper, predictor, clouds
        with same_origin_only(host):  # a page of another origin may not read the scene or move the sliders
            self.server = viser.ViserServer(host=host, port=port, verbose=False)
        self.server.scene.set_up_direction("+z")
        self._quiet = False  # True while several sliders are set at once: one update at the end
        self._collision = SelfCollision(gripper)
        self._surface = predictor.surface() if predictor is not None else SurfaceSamples(gripper, OWN_SEED)
        self._distance = SurfaceDistance(gripper, self._surface)
        self._samples: torch.Tensor | None = None  # (K, J) latent samples of the current cloud
        self.pose = torch.eye(4)  # (4, 4): the root frame in the shown cloud's frame (the answer's)
        self.last_answer: Answer | None = None  # the answer the hand was last set to
        self.hand = HandMeshes(self.server.scene, gripper, "/hand", HAND_COLOUR)
        self._build_joint_sliders()
        if clouds is not None:
            self._build_cloud_widgets(num_samples, refine_steps)
        self._build_explorer_widgets()
        self.status = self.server.gui.add_markdown("")
        self.server.on_client_connect(self._aim_camera)
        if clouds is not None:
            self.show_cloud(clouds.labels[0], 0)
        else:
            self.update()

    @property
    def url(self) -> str:
        return f"http://{self.server.get_host()}:{self.server.get_port()}"

    # ---- widgets ----------------------------------------------------------------------
    def _build_joint_sliders(self) -> None:
        k, gui = self.gripper.kinematics, self.server.gui
        self.sliders = []
        with gui.add_folder("Joints (rad)"):
            for name, lo, hi, q0 in zip(k.joint_names, k.lower.tolist(), k.upper.tolist(), self.gripper.q_zero):
                slider = gui.add_slider(name, min=lo, max=hi, step=(hi - lo) / 200, initial_value=float(q0))
                slider.on_update(lambda _: self.update())
                self.sliders.append(slider)

    def _build_cloud_widgets(self, num_samples: int, refine_steps: int) -> None:
        gui, clouds = self.server.gui, self.clouds
        with gui.add_folder("Cloud"):
            self.file = gui.add_dropdown("file", clouds.labels, initial_value=clouds.labels[0])
            first = clouds.sources[clouds.labels[0]]
            self.index = gui.add_slider("index", min=0, max=max(len(first) - 1, 1), step=1, initial_value=0,
                                        disabled=len(first) == 1)
            answers = ANSWERS if clouds.joints is not None else ANSWERS[:-1]
            self.answer = gui.add_dropdown("answer", answers, initial_value=answers[0])
            self.num_samples = gui.add_number("K samples", initial_value=num_samples, min=2, max=256, step=1)
            self.refine_steps = gui.add_number("refinement steps", initial_value=refine_steps, min=1, max=100, step=1)
            self.show_samples = gui.add_checkbox("K samples' keypoints", initial_value=False)
            self.show_truth = gui.add_checkbox("ground-truth hand", initial_value=False,
                                               disabled=clouds.joints is None)
        self.file.on_update(lambda _: self._on_file())
        self.index.on_update(lambda _: self.show_cloud(self.file.value, int(self.index.value)))
        for widget in (self.answer, self.num_samples, self.refine_steps):
            widget.on_update(lambda _: self.show_answer())
        self.show_samples.on_update(lambda _: self._draw_samples())
        self.show_truth.on_update(lambda _: self._draw_truth())
        self.truth = HandMeshes(self.server.scene, self.gripper, "/truth", TRUTH_COLOUR, opacity=0.45)
        self.truth.visible = False

    def _build_explorer_widgets(self) -> None:
        gui = self.server.gui
        with gui.add_folder("Gripper"):
            self.show_hand = gui.add_checkbox("meshes", initial_value=True)
            self.show_kinds = {kind: gui.add_checkbox(f"{kind.value} cloud", initial_value=self.clouds is None
                                                      and kind is CloudKind.DENSE) for kind in CloudKind}
            self.show_keypoints = gui.add_checkbox("keypoints", initial_value=self.clouds is None)
            self.show_spheres = gui.add_checkbox("collision spheres", initial_value=False)
        for widget in (self.show_hand, self.show_keypoints, self.show_spheres, *self.show_kinds.values()):
            widget.on_update(lambda _: self.update())
        self._samplers: dict[CloudKind, CloudSampler | None] = {}

    def _aim_camera(self, client) -> None:
        """Look at the hand (where the answer put it) from the front and above, at a distance that fits it."""
        kp = self._in_view(self.gripper.keypoints_of(self.gripper.q_zero[None])[0]).numpy()
        centre, size = kp.mean(0), float(np.linalg.norm(kp.max(0) - kp.min(0)))
        client.camera.up_direction = (0.0, 0.0, 1.0)
        client.camera.position = tuple(centre + size * np.array([0.55, -0.55, 0.4]))
        client.camera.look_at = tuple(centre)

    # ---- what the page shows ----------------------------------------------------------
    def joints(self) -> torch.Tensor:
        """The sliders' configuration, ``(J,)`` radians."""
        return torch.tensor([s.value for s in self.sliders], dtype=torch.float32)

    def set_joints(self, q: torch.Tensor) -> None:
        """Move every slider (and so the hand) to ``(J,)`` radians, with one update."""
        self._quiet = True
        try:
            for slider, value in zip(self.sliders, q.tolist()):
                slider.value = float(min(max(value, slider.min), slider.max))
        finally:
            self._quiet = False
        self.update()

    def show_cloud(self, label: str, index: int) -> None:
        """Draw cloud ``index`` of source ``label`` and put the hand at the chosen answer for it; the
        model answers the cloud resampled to its point count (:func:`~gripper_cvae.data.cloud_files.resample`)."""
        frame = self.clouds.sources[label][index]
        n = self.predictor.model.hparams.num_points
        self._model_points = resample(frame.points, n, seed=index)
        shown = frame.points
        if len(shown) > DISPLAY_POINTS:
            shown = shown[torch.randperm(len(shown), generator=torch.Generator().manual_seed(index))[:DISPLAY_POINTS]]
        self._points, self._frame = shown, frame
        self.server.scene.add_point_cloud("/cloud", shown.numpy(), colors=(200, 200, 200), point_size=0.002,
                                          point_shape="circle")
        self.show_answer()
        self._draw_truth()

    def show_answer(self) -> None:
        """Set the sliders to the answer the dropdown names for the current cloud."""
        if self.clouds is None:
            return
        p, choice = self._model_points[None], self.answer.value
        k, steps = int(self.num_samples.value), int(self.refine_steps.value)
        if choice == "best of K, chosen without ground truth":
            answer = self.predictor.predict(p, k, seeded_generator(OWN_SEED, int(self.index.value)), select=True)
        elif choice == "refined":
            answer = self.predictor.predict(p, refine=steps)
        else:  # the ground truth has joints only: it is drawn at the model's pose
            answer = self.predictor.predict(p)
        self.last_answer = answer
        self.pose = answer.pose[0].cpu()
        self._draw_samples()
        self._draw_truth()
        self.set_joints(self._truth() if choice == "ground truth" else answer.joints[0])

    def _truth(self) -> torch.Tensor | None:
        if self.clouds.joints is None or self.file.value != self.clouds.labels[0]:
            return None
        return self.clouds.joints[int(self.index.value)]

    def _on_file(self) -> None:
        n = len(self.clouds.sources[self.file.value])
        self._quiet = True
        self.index.max, self.index.disabled = max(n - 1, 1), n == 1
        self.index.value = 0
        self._quiet = False
        self.show_cloud(self.file.value, 0)

    def _draw_samples(self) -> None:
        if not self.show_samples.value:
            self.server.scene.add_point_cloud("/samples", np.zeros((0, 3), np.float32), colors=(0, 0, 0),
                                              visible=False)
            return
        k = int(self.num_samples.value)
        generator = seeded_generator(OWN_SEED, int(self.index.value))
        q = self.predictor.predict(self._model_points[None], k, generator).joints[0]
        kp = self._in_view(self.gripper.keypoints_of(q).reshape(-1, 3)).numpy()  # (K C, 3)
        hue = np.repeat(np.linspace(0, 1, k, endpoint=False), len(self.gripper.cloud_links))
        from matplotlib import colormaps

        colours = (colormaps["hsv"](hue)[:, :3] * 255).astype(np.uint8)
        self.server.scene.add_point_cloud("/samples", kp, colors=colours, point_size=0.006, point_shape="circle")

    def _draw_truth(self) -> None:
        truth = self._truth() if self.clouds is not None else None
        self.truth.visible = bool(self.show_truth.value) and truth is not None
        if truth is not None:
            self.truth.pose(truth, self.pose)

    def update(self) -> None:
        """Redraw what depends on the sliders: the hand, the point colours, the explorer's layers."""
        if self._quiet:
            return
        q = self.joints()
        with self.server.atomic():
            self.hand.pose(q, self.pose)
            self.hand.visible = bool(self.show_hand.value)
            lines = []
            if self.clouds is not None:
                root = canonical(self._points[None], self.pose[None]).to(torch.float32)  # the answered root frame
                distance = self._distance(root, torch.as_tensor(q, dtype=torch.float32)[None])[0]
                self.server.scene.add_point_cloud("/cloud", self._points.numpy(), colors=distance_colours(distance),
                                                  point_size=0.002, point_shape="circle")
                mm = distance * 1000
                frame = self._frame
                dropped = f", {frame.dropped} non-finite dropped" if frame.dropped else ""
                lines.append(f"**{frame.label}**: {len(frame.points)} points{dropped}; distance to the shown hand's "
                             f"surface: median {mm.median():.1f} mm, 90% under {mm.quantile(0.9):.1f} mm (green 0, "
                             f"red 10 mm or more)")
            self._draw_kinds(q)
            lines.append(self._draw_keypoints_and_collision(q))
            self.status.content = "\n\n".join(lines)

    def _draw_kinds(self, q: torch.Tensor) -> None:
        frames = self.gripper.cloud_frames(q[None])
        for kind, box in self.show_kinds.items():
            if not box.value:
                self.server.scene.add_point_cloud(f"/kinds/{kind.value}", np.zeros((0, 3), np.float32),
                                                  colors=(0, 0, 0), visible=False)
                continue
            if kind not in self._samplers:
                try:
                    self._samplers[kind] = CloudSampler(self.gripper, self._surface, kind)
                except GripperError:  # a gripper without, e.g., a handprint region
                    self._samplers[kind] = None
            sampler = self._samplers[kind]
            if sampler is not None:
                points = self._in_view(sampler(frames, seeded_generator(OWN_SEED))[0]).numpy()
                self.server.scene.add_point_cloud(f"/kinds/{kind.value}", points, colors=KIND_COLOURS[kind],
                                                  point_size=0.003, point_shape="circle")

    def _draw_keypoints_and_collision(self, q: torch.Tensor) -> str:
        """Keypoints, collision spheres (radius delta / 2: two touch when their pair is at delta), and
        the self-collision state as text."""
        kp = self.gripper.keypoints_of(q[None])
        distances = self._collision.distances(kp)[0]
        kp = self._in_view(kp[0])[None]
        colliding = (distances < self._collision.delta).nonzero().flatten().tolist()
        hit = {int(i) for p in colliding for i in self._collision.pairs[p].tolist()}
        colours = np.array([(230, 40, 40) if i in hit else (30, 30, 30) for i in range(kp.shape[1])], np.uint8)
        self.server.scene.add_point_cloud("/keypoints", kp[0].numpy(), colors=colours, point_size=0.008,
                                          point_shape="circle", visible=bool(self.show_keypoints.value))
        radius = self._sphere_radius()
        for i, (point, r) in enumerate(zip(kp[0].numpy(), radius)):
            self.server.scene.add_icosphere(f"/spheres/{i}", radius=float(r), color=tuple(colours[i].tolist()),
                                            opacity=0.35, position=tuple(point),
                                            visible=bool(self.show_spheres.value))
        if not colliding:
            return "**collision-free** (self-collision filter: every tested keypoint pair at least its delta apart)"
        links = self.gripper.cloud_links
        pairs = "; ".join(f"{links[a]} - {links[b]} {distances[p] * 1000:.1f} mm < {self._collision.delta[p] * 1000:.0f} mm"
                          for p, (a, b) in ((p, self._collision.pairs[p].tolist()) for p in colliding[:6]))
        more = f" and {len(colliding) - 6} more" if len(colliding) > 6 else ""
        return f"**self-collision**: {pairs}{more}"

    def _in_view(self, points: torch.Tensor) -> torch.Tensor:
        """Root-frame points ``(M, 3)`` -> the shown cloud's frame (through :attr:`pose`)."""
        return apply(self.pose[None].to(points), points[None])[0]

    def _sphere_radius(self) -> np.ndarray:
        """Half the smallest delta of the pairs each keypoint is tested in (0 if it is in none)."""
        c = self._collision
        radius = np.zeros(len(self.gripper.cloud_links))
        for (a, b), d in zip(c.pairs.tolist(), c.delta.tolist()):
            for i in (a, b):
                radius[i] = d / 2 if radius[i] == 0 else min(radius[i], d / 2)
        return radius

    def serve_forever(self) -> None:
        """Block until interrupted (Ctrl+C), then stop the server."""
        try:
            self.server.sleep_forever()
        except KeyboardInterrupt:
            pass
        finally:
            self.server.stop()


def read_clouds(path: str | Path, units: str = "m", joints: str | Path | None = None,
                gripper: Gripper | None = None, topic: str | None = None) -> Clouds:
    """Clouds to browse from a file, a folder or a ROS bag
    (:func:`~gripper_cvae.data.cloud_files.read_clouds`), grouped by the file they come from;
    ``joints``: a joint file (``.npy``, ``.csv``, a grasp dataset's) with one configuration per
    cloud of the first file."""
    from ..data import cloud_files
    from ..data.joint_sets import load_joint_set

    sources: dict[str, list[Frame]] = {}
    for frame in cloud_files.read_clouds(path, units, topic):
        sources.setdefault(frame.label.split("[")[0], []).append(frame)
    truth = load_joint_set(joints, gripper).joints if joints is not None else None
    return Clouds(sources, truth)
