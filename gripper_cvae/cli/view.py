"""``gripper-cvae view [CLOUDS] [--ckpt_path P | --gripper G]``: the 3D viewer in the browser.

* ``view CLOUDS``: each cloud with the predicted hand (the checkpoint's, else the gripper's
  shipped model of ``--data.cloud``; ``--frame any``: its model for clouds in any frame, the hand
  drawn at the answered pose), joint sliders and answer widgets; ``--joints FILE`` adds the
  ground truth. ``CLOUDS`` is a ``.npy``/``.npz``/``.ply``/``.pcd`` file, a ROS bag (``--data.topic``
  picks its PointCloud2 topic) or a folder of them (:mod:`gripper_cvae.data.cloud_files`).
* ``view --gripper NAME|PATH``: the gripper explorer (hand, sliders, cloud kinds, keypoints,
  collision spheres and state), the page to open while making a gripper folder.
* ``view CLOUDS --rerun out.rrd``: no page; every cloud and its predicted hand go into a
  Rerun recording, in order and with its time (``rerun out.rrd`` replays it).

The model options are ``predict``'s (:func:`~gripper_cvae.cli.options.add_model_options`).
"""

from __future__ import annotations

import argparse

from .options import add_model_options, chosen_model, renamed


def add_parser(sub, common: argparse.ArgumentParser) -> None:
    """Add the ``view`` verb to the top-level ``sub`` parsers."""
    view = sub.add_parser("view", help="3D viewer in the browser: clouds with predicted hands, or a gripper explorer",
                          parents=[common])
    view.add_argument("clouds", nargs="?", help="a cloud file (.npy, .npz, .ply, .pcd), a ROS bag, or a folder of "
                                                "them; none: the gripper explorer")
    add_model_options(view)
    view.add_argument("--data.topic", dest="topic", help="the bag's sensor_msgs/PointCloud2 topic (needed when it "
                                                         "has several)")
    view.add_argument("--data.units", dest="units", choices=["m", "mm"], default="m",
                      help="unit of the clouds (default m)")
    view.add_argument("--joints", metavar="FILE",
                      help="true joints, one row per cloud (.npy, .csv, a grasp dataset's file: docs/evaluation.md)")
    view.add_argument("--host", default="127.0.0.1", help="interface to serve on (default localhost only)")
    view.add_argument("--port", type=int, default=8080, help="port (default 8080)")
    view.add_argument("--rerun", metavar="OUT.rrd", help="write a Rerun recording of the clouds instead of serving")
    view.add_argument("--predictor.track", dest="track", choices=["true", "false"], default="false",
                      help="with --rerun: the clouds are frames of one stream, each answered from the one before "
                           "(as predict --predictor.track true); the recording's 'tracked' scalar says which")
    for old, new in (("--cloud", "--data.cloud"), ("--topic", "--data.topic"), ("--units", "--data.units")):
        renamed(view, old, new)
    view.set_defaults(fn=run)


def run(args) -> int:
    from ..data import cloud_files
    from ..errors import GripperError
    from ..gripper.gripper import load_gripper
    from ..gripper.registry import DEFAULT_GRIPPER
    from ..inference.predictor import Predictor
    from ..viewer import Viewer, read_clouds, write_recording

    if args.track == "true" and not args.rerun:
        raise GripperError("--predictor.track true answers a stream for a recording: give --rerun OUT.rrd")
    predictor, inputs = None, []
    if args.ckpt_path or args.clouds:
        model, ckpt, joint_model = chosen_model(args)
        # refine_steps: a tracked stream's full answers (the first frame, a lost track)
        predictor = Predictor(model, joint_model=joint_model, track=args.track == "true", refine_steps=8)
        gripper, inputs = model.gripper, [ckpt, *([args.joints_ckpt_path] if joint_model is not None and
                                                  args.joints_ckpt_path else [])]
    else:
        gripper = load_gripper(args.gripper or DEFAULT_GRIPPER)
    if args.rerun:
        if not args.clouds:
            raise GripperError("--rerun records clouds: give a cloud file, a bag or a folder")
        count = write_recording(predictor, cloud_files.read_clouds(args.clouds, args.units, args.topic), args.rerun,
                                inputs=[args.clouds, *cloud_files.files_in(args.clouds), *inputs])
        print(f"gripper-cvae: wrote {args.rerun} ({count} clouds with their predicted hands; replay: rerun "
              f"{args.rerun})")
        return 0
    clouds = read_clouds(args.clouds, args.units, args.joints, gripper, args.topic) if args.clouds else None
    viewer = Viewer(gripper, predictor, clouds, host=args.host, port=args.port)
    print(f"gripper-cvae: viewer at {viewer.url} (Ctrl+C stops it)", flush=True)
    viewer.serve_forever()
    return 0
