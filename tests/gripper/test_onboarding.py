"""``gripper-cvae grippers new``: a starter folder from a downloaded URDF, mesh paths in both
``package://`` styles."""

from __future__ import annotations

import pytest
import trimesh
import yaml

from gripper_cvae import GripperError, load_gripper
from gripper_cvae.cli.grippers import check_gripper
from gripper_cvae.cli.main import main
from gripper_cvae.data.sampling import PairSampler
from tests.helpers import pincer_urdf


def downloaded(tmp_path, style: str):
    """A URDF as users download them: the palm a mesh under a ROS package or beside the URDF."""
    if style == "ros":  # package://<package>/...: resolved from the folder that holds <package>/
        root, uri = tmp_path / "ws" / "my_hand_description", "package://my_hand_description/meshes/palm.stl"
        urdf_dir = root / "urdf"
    else:  # pybullet: package://meshes/... relative to the URDF's own folder
        root, uri = tmp_path / "pb", "package://meshes/palm.stl"
        urdf_dir = root
    (root / "meshes").mkdir(parents=True)
    urdf_dir.mkdir(parents=True, exist_ok=True)
    trimesh.creation.box((0.08, 0.02, 0.08)).export(root / "meshes" / "palm.stl")
    path = urdf_dir / "my_hand.urdf"
    path.write_text(pincer_urdf(palm_geometry=f'<mesh filename="{uri}"/>'))
    return path


@pytest.mark.parametrize("style", ["ros", "pybullet"])
def test_new_writes_every_default_and_the_folder_checks(tmp_path, style, capsys):
    urdf = downloaded(tmp_path, style)
    folder = tmp_path / "grippers" / "my_hand"
    assert main(["grippers", "new", str(folder), "--urdf", str(urdf)]) == 0
    report = capsys.readouterr().out
    for guess in ("joints.actuated: 3 movable joints", "palm.link: palm", "fingers:", "collision.delta:"):
        assert guess in report
    written = yaml.safe_load((folder / "gripper.yaml").read_text())
    assert written["joints"]["actuated"] == ["left_base", "left_tip", "right_base"]
    assert set(written["links"]["keypoints"]) == {"palm", "left_prox", "right_prox", "left_dist", "right_dist"}
    assert set(written["fingers"]) == {"left_prox", "right_prox"}
    g = load_gripper(folder, log=lambda *_: None)
    assert g.meshes["palm"].extents == pytest.approx([0.08, 0.02, 0.08])  # the package:// mesh was found
    # delta was chosen for about 75% acceptance, and the folder passes the check as written
    assert 0.6 < PairSampler(g).acceptance_rate(4096, seed=1) < 0.9
    assert check_gripper(folder, configs=2000, out=lambda *_: None) == []


def test_new_refuses_to_overwrite_and_names_a_missing_urdf(tmp_path, capsys):
    urdf = downloaded(tmp_path, "pybullet")
    folder = tmp_path / "mine"
    assert main(["grippers", "new", str(folder), "--urdf", str(urdf)]) == 0
    before = (folder / "gripper.yaml").read_text()
    assert main(["grippers", "new", str(folder), "--urdf", str(urdf)]) == 2
    assert "already has a gripper.yaml; pass --force" in capsys.readouterr().err
    assert (folder / "gripper.yaml").read_text() == before  # nothing lost
    assert main(["grippers", "new", str(folder), "--urdf", str(urdf), "--force"]) == 0
    with pytest.raises(GripperError, match="URDF file not found"):
        from gripper_cvae.gripper.onboarding import new_gripper
        new_gripper(tmp_path / "other", tmp_path / "missing.urdf")


def test_a_bad_urdf_leaves_the_folder_as_it_was(tmp_path, capsys):
    urdf = downloaded(tmp_path, "pybullet")
    broken = tmp_path / "broken.urdf"
    broken.write_text(urdf.read_text().replace("</robot>", ""))  # does not parse
    # --force over a working folder: the working manifest survives the failed run
    folder = tmp_path / "mine"
    assert main(["grippers", "new", str(folder), "--urdf", str(urdf)]) == 0
    working = (folder / "gripper.yaml").read_text()
    assert main(["grippers", "new", str(folder), "--urdf", str(broken), "--force"]) == 2
    assert (folder / "gripper.yaml").read_text() == working
    assert sorted(p.name for p in folder.iterdir()) == ["gripper.yaml"]  # no temporary file left either
    # a new folder: nothing is written, so the retry needs no --force
    fresh = tmp_path / "fresh"
    assert main(["grippers", "new", str(fresh), "--urdf", str(broken)]) == 2
    assert not (fresh / "gripper.yaml").exists()
    assert main(["grippers", "new", str(fresh), "--urdf", str(urdf)]) == 0
    capsys.readouterr()
