"""A Rerun recording (``.rrd``) of clouds over time with the hand predicted for each.

The link meshes are logged once (static) under ``hand/<link>``; every cloud then logs its
points under ``cloud`` (in its own frame), each link's pose in that frame (FK at the answered
joints, moved by the answered root-frame pose: :attr:`~gripper_cvae.inference.answer.Answer.pose`)
as a ``Transform3D`` of ``hand/<link>``, the root frame's pose as one of ``root``, and the
joints as scalars under ``joints/<name>`` (radians), with a tracking predictor
(``Predictor(track=True)``: each cloud a frame of one stream) ``tracked`` (1: answered from the frame
before, 0: in full), on the ``cloud`` timeline (its index) and,
where the source knows it (a bag message's stamp, a file's modification time), the ``time``
timeline (seconds since the epoch). ``rerun out.rrd``
replays it; :func:`read_recording` reads it back.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np

from ..data.cloud_files import Frame, resample
from ..inference.predictor import Predictor
from ..outputs import staged
from .hand import HAND_COLOUR


def write_recording(predictor: Predictor, clouds: Iterable[Frame], path: str | Path,
                    inputs: Sequence[str | Path] = ()) -> int:
    """Log every cloud (:class:`~gripper_cvae.data.cloud_files.Frame`: its points, any count, and its
    time) and the hand predicted for it (the cloud resampled to the model's point count) to
    ``path``; returns how many clouds were logged. ``path`` is refused when it is one of
    ``inputs``, and replaced only when every cloud was answered (:func:`~gripper_cvae.outputs.staged`)."""
    with staged([path], inputs) as (partial,):
        return _record(predictor, clouds, partial)


def _record(predictor: Predictor, clouds: Iterable[Frame], path: Path) -> int:
    import rerun as rr

    g = predictor.model.gripper
    rec = rr.RecordingStream("gripper-cvae")
    rec.save(str(path))
    for ln in g.cloud_links:
        mesh = g.meshes[ln]
        rec.log(f"hand/{ln}", rr.Mesh3D(vertex_positions=np.asarray(mesh.vertices, np.float32),
                                        triangle_indices=np.asarray(mesh.faces, np.uint32),
                                        albedo_factor=[*(c / 255 for c in HAND_COLOUR), 1.0]), static=True)
    count = 0
    n = predictor.model.hparams.num_points
    for index, frame in enumerate(clouds):
        points = resample(frame.points, n, seed=index)[None]
        answer = (predictor.predict(points) if predictor.tracker is None else predictor.tracker(points)).cpu()
        rec.set_time("cloud", sequence=index)
        if frame.time is not None:
            rec.set_time("time", timestamp=frame.time)
        rec.log("cloud", rr.Points3D(frame.points.numpy()))
        pose = answer.pose[0].numpy()
        rec.log("root", rr.Transform3D(translation=pose[:3, 3], mat3x3=pose[:3, :3]))
        for ln, link in zip(g.cloud_links, answer.link_frames(g).numpy()):
            rec.log(f"hand/{ln}", rr.Transform3D(translation=link[:, 3], mat3x3=link[:, :3]))
        for name, value in zip(g.joint_names, answer.joints[0].tolist()):
            rec.log(f"joints/{name}", rr.Scalars(value))
        if answer.tracked is not None:
            rec.log("tracked", rr.Scalars(float(answer.tracked[0])))
        count += 1
    rec.flush()
    rec.disconnect()
    return count


def read_recording(path: str | Path) -> dict[str, list]:
    """Entity path -> the Arrow record batches Rerun's own reader (``rerun.chunk.RrdReader``)
    finds for it in ``path``."""
    from rerun.chunk import RrdReader

    found: dict[str, list] = {}
    for chunk in RrdReader(str(path)).stream().to_chunks():
        found.setdefault(chunk.entity_path, []).append(chunk.to_record_batch())
    return found
