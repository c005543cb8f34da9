"""Asset sources: a pinned wheel unpacked once into the cache, offline copies, installed packages."""

from __future__ import annotations

import hashlib
import sys
import zipfile

import pytest

from gripper_cvae import GripperError, load_gripper
from gripper_cvae.assets import asset_dir, resolve
from gripper_cvae.manifest import AssetSource

from conftest import pincer_urdf, write_gripper


def make_wheel(folder, name="toyhands", version="1.0"):
    """A wheel holding a gripper model under toyhands/models/pincer, plus files that must not be unpacked."""
    folder.mkdir(parents=True, exist_ok=True)
    wheel = folder / f"{name}-{version}-py3-none-any.whl"
    with zipfile.ZipFile(wheel, "w") as zf:
        zf.writestr("toyhands/models/pincer/pincer.urdf", pincer_urdf())
        zf.writestr("toyhands/models/pincer/LICENSE", "BSD")
        zf.writestr("toyhands/other/big.bin", "x" * 1000)
        # a second hand in the same wheel, as mani-skill carries several; its URDF has a
        # simulator extension with an undeclared namespace prefix, as published URDFs do
        drake = '<drake:collision_filter_group name="g"><drake:member link="palm"/></drake:collision_filter_group>'
        zf.writestr("toyhands/models/twin/pincer.urdf", pincer_urdf().replace("</robot>", drake + "\n</robot>"))
        zf.writestr(f"{name}-{version}.dist-info/licenses/LICENSE.txt", "MIT")
    return wheel, hashlib.sha256(wheel.read_bytes()).hexdigest()


def wheel_manifest(sha):
    return f"""model:
  urdf: pincer.urdf
  source:
    wheel: toyhands==1.0
    sha256: "{sha}"
    subfolder: toyhands/models/pincer
    licence: [LICENSE]
palm:
  normal: [0, 1, 0]
clouds:
  surface_points: 3000
  min_points_per_link: 200
"""


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("GRIPPER_CVAE_CACHE", str(tmp_path / "cache"))
    return tmp_path / "cache"


def test_offline_wheel_is_checked_unpacked_and_reused(tmp_path, cache, monkeypatch, capsys):
    wheel, sha = make_wheel(tmp_path / "offline")
    monkeypatch.setenv("GRIPPER_CVAE_ASSETS", str(tmp_path / "offline"))
    folder = tmp_path / "hand"
    folder.mkdir()
    (folder / "gripper.yaml").write_text(wheel_manifest(sha))
    g = load_gripper(folder)
    assert g.num_joints == 3
    root = asset_dir(AssetSource(wheel="toyhands==1.0", sha256=sha))
    assert g.urdf_path == root / "toyhands/models/pincer/pincer.urdf"
    assert (root / "toyhands/models/pincer/LICENSE").read_text() == "BSD"
    assert (root / "toyhands-1.0.dist-info/licenses/LICENSE.txt").is_file()
    assert not (root / "toyhands/other").exists()  # only the subfolder is unpacked
    assert "unpacking" in capsys.readouterr().out
    wheel.unlink()  # the cache alone serves the second load
    assert load_gripper(folder).urdf_path == g.urdf_path
    assert "unpacking" not in capsys.readouterr().out


def test_two_grippers_from_one_wheel_keep_both_subfolders(tmp_path, cache, monkeypatch, capsys):
    _, sha = make_wheel(tmp_path / "offline")
    monkeypatch.setenv("GRIPPER_CVAE_ASSETS", str(tmp_path / "offline"))
    for name, sub in (("hand", "pincer"), ("twin", "twin")):
        (tmp_path / name).mkdir()
        (tmp_path / name / "gripper.yaml").write_text(wheel_manifest(sha).replace("models/pincer", f"models/{sub}"))
    first = load_gripper(tmp_path / "hand").urdf_path
    second = load_gripper(tmp_path / "twin")  # parses despite <drake:...> without xmlns:drake
    assert second.num_joints == 3 and first.is_file()  # unpacking the twin kept the first hand
    capsys.readouterr()
    assert load_gripper(tmp_path / "hand").urdf_path == first
    assert "unpacking" not in capsys.readouterr().out  # both stay cached


def test_unpacked_offline_copy_is_used_in_place(tmp_path, cache, monkeypatch):
    copy = tmp_path / "copied" / "toyhands-1.0" / "toyhands/models/pincer"
    write_gripper(copy)
    monkeypatch.setenv("GRIPPER_CVAE_ASSETS", str(tmp_path / "copied"))
    folder = tmp_path / "hand"
    folder.mkdir()
    (folder / "gripper.yaml").write_text(wheel_manifest("0" * 64))
    assert load_gripper(folder).urdf_path == copy / "pincer.urdf"


def test_hash_mismatch_names_the_field(tmp_path, cache, monkeypatch):
    make_wheel(tmp_path / "offline")
    monkeypatch.setenv("GRIPPER_CVAE_ASSETS", str(tmp_path / "offline"))
    folder = tmp_path / "hand"
    folder.mkdir()
    (folder / "gripper.yaml").write_text(wheel_manifest("ab" * 32))
    with pytest.raises(GripperError) as info:
        load_gripper(folder)
    msg = str(info.value)
    assert "gripper.yaml" in msg and "model.source.sha256" in msg and "expects " + "ab" * 32 in msg
    assert not (cache / "assets").exists() or not any((cache / "assets").iterdir())


def test_unreachable_wheel_says_what_to_run(tmp_path, cache, monkeypatch):
    monkeypatch.delenv("GRIPPER_CVAE_ASSETS", raising=False)
    # a pip that has no index and no links: the fetch fails as on a machine without access
    monkeypatch.setenv("PIP_NO_INDEX", "1")
    monkeypatch.setenv("PIP_FIND_LINKS", str(tmp_path))
    source = AssetSource(wheel="toyhands==1.0", sha256="0" * 64, subfolder="toyhands/models/pincer")
    with pytest.raises(GripperError) as info:
        resolve(source, tmp_path / "gripper.yaml", log=lambda *_: None)
    msg = str(info.value)
    assert "python -m pip download --no-deps toyhands==1.0 -d gripper-assets" in msg
    assert "GRIPPER_CVAE_ASSETS" in msg


def test_installed_package_source(tmp_path, monkeypatch):
    write_gripper(tmp_path / "site" / "toyhands_pkg" / "models")
    (tmp_path / "site" / "toyhands_pkg" / "__init__.py").write_text("")
    monkeypatch.syspath_prepend(str(tmp_path / "site"))
    folder = tmp_path / "hand"
    folder.mkdir()
    (folder / "gripper.yaml").write_text("model:\n  urdf: pincer.urdf\n  source:\n    package: toyhands_pkg\n"
                                         "    subfolder: models\n")
    assert load_gripper(folder).urdf_path == tmp_path / "site/toyhands_pkg/models/pincer.urdf"
    (folder / "gripper.yaml").write_text("model:\n  urdf: pincer.urdf\n  source:\n    package: no_such_pkg_xyz\n")
    with pytest.raises(GripperError, match="pip install no_such_pkg_xyz"):
        load_gripper(folder)
    sys.modules.pop("toyhands_pkg", None)


def test_assets_flag_points_to_an_offline_folder(tmp_path, cache, monkeypatch, capsys):
    from gripper_cvae.cli import main

    monkeypatch.setenv("GRIPPER_CVAE_ASSETS", "")  # restored after the test, though main() sets it
    _, sha = make_wheel(tmp_path / "offline")
    folder = tmp_path / "hand"
    folder.mkdir()
    (folder / "gripper.yaml").write_text(wheel_manifest(sha))
    assert main(["--assets", str(tmp_path / "offline"), "grippers", "check", str(folder), "--configs", "500"]) == 0
    assert "unpacking toyhands/models/pincer" in capsys.readouterr().out
