"""Model fetch: pinned hashes, clear errors, never a half-written cache.

The pinned mediapipe 0.10.21 wheel is downloaded once per session from PyPI (pip's cache
makes repeat runs fast); the tampered copies are that real wheel with one byte changed.
"""

from __future__ import annotations

import argparse
import hashlib
import shutil
import struct
import sys
import zipfile
from pathlib import Path

import pytest
from gesture_teleop.daemon.perception import models

LITE_PALM = "mediapipe/modules/palm_detection/palm_detection_lite.tflite"


@pytest.fixture(scope="session")
def wheel(tmp_path_factory: pytest.TempPathFactory) -> Path:
    dest = tmp_path_factory.mktemp("wheel")
    path = models.download_wheel(dest)
    assert models.sha256_file(path) == models.WHEEL_SHA256
    return path


@pytest.fixture(scope="session")
def built_cache(wheel: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One real build from the wheel; tests that only need a good cache copy it."""
    cache = tmp_path_factory.mktemp("built") / "models"
    models.fetch_models(cache, wheel=wheel)
    return cache


def _copy_cache(built: Path, dest: Path) -> Path:
    shutil.copytree(built, dest)
    return dest


def _tampered(wheel: Path, dest: Path, member: str) -> Path:
    out = dest / "tampered.whl"
    with zipfile.ZipFile(wheel) as src, zipfile.ZipFile(out, "w") as dst:
        for name in models.SOURCE_SHA256:
            data = bytearray(src.read(name))
            if name == member:
                data[len(data) // 2] ^= 0xFF
            dst.writestr(name, bytes(data))
    return out


def _data_offset(data: bytes, info: zipfile.ZipInfo) -> int:
    name_len, extra_len = struct.unpack(
        "<HH", data[info.header_offset + 26 : info.header_offset + 30]
    )
    return info.header_offset + 30 + name_len + extra_len


def _misaligned_tensor_buffers(model: bytes) -> int:
    """Tensor data buffers not on a 4-byte boundary (file offset): TFLite copies those
    ("unaligned buffer ... required alignment 4"). Google's files use 4; ours use 16."""
    from mediapipe.tasks.metadata import schema_py_generated as tflite_fb

    root = tflite_fb.Model.GetRootAsModel(model, 0)
    bad = 0
    for i in range(root.BuffersLength()):
        buffer = root.Buffers(i)
        field = buffer._tab.Offset(4)  # Buffer.data
        if field and buffer.DataLength() >= 4:
            bad += buffer._tab.Vector(field) % 4 != 0
    return bad


def _listing(folder: Path) -> dict[str, str]:
    return {
        p.name: hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.iterdir())
        if p.name != ".fetch.lock"
    }


def test_fetch_builds_verified_bundles(built_cache: Path) -> None:
    cache = built_cache
    assert sorted(_listing(cache)) == sorted(spec.filename for spec in models.BUNDLES.values())
    for spec in models.BUNDLES.values():
        path = cache / spec.filename
        assert models.sha256_file(path) == spec.sha256
        with zipfile.ZipFile(path) as bundle:
            assert sorted(bundle.namelist()) == sorted(spec.members)
            for name in bundle.namelist():
                assert models.has_normalization_metadata(bundle.read(name)), name
            for info in bundle.infolist():
                assert _data_offset(path.read_bytes(), info) % models.ZIP_MEMBER_ALIGNMENT == 0
                assert _misaligned_tensor_buffers(bundle.read(info.filename)) == 0
    paths = models.ensure_models(cache, variant="lite", allow_fetch=False)
    assert paths.hand == cache / "hand_landmarker_lite.task"
    assert paths.pose == cache / "pose_landmarker_full.task"


def test_sha256_mismatch_is_clear_and_leaves_no_half_written_cache(
    wheel: Path, tmp_path: Path
) -> None:
    bad = _tampered(wheel, tmp_path, LITE_PALM)
    cache = tmp_path / "models"
    with pytest.raises(models.ModelIntegrityError) as info:
        models.fetch_models(cache, wheel=bad)
    message = str(info.value)
    assert "sha256 mismatch" in message and LITE_PALM in message
    assert models.SOURCE_SHA256[LITE_PALM] in message
    assert "nothing was written" in message
    assert _listing(cache) == {}  # no bundle, no temp folder


def test_failed_refetch_keeps_existing_good_cache(
    wheel: Path, built_cache: Path, tmp_path: Path
) -> None:
    cache = _copy_cache(built_cache, tmp_path / "models")
    before = _listing(cache)
    with pytest.raises(models.ModelIntegrityError):
        models.fetch_models(cache, wheel=_tampered(wheel, tmp_path, LITE_PALM))
    assert _listing(cache) == before


def test_corrupt_cached_bundle_is_detected_and_replaced(
    wheel: Path, built_cache: Path, tmp_path: Path
) -> None:
    cache = _copy_cache(built_cache, tmp_path / "models")
    target = cache / models.BUNDLES["hand_full"].filename
    target.write_bytes(target.read_bytes()[:1000])  # truncated, as by a full disk
    assert not models.cached_models_ok(cache)
    with pytest.raises(models.ModelUnavailableError, match="gesture-daemon models fetch"):
        models.ensure_models(cache, allow_fetch=False)
    models.fetch_models(cache, wheel=wheel)
    assert models.ensure_models(cache, allow_fetch=False).hand == target


def test_no_models_and_no_fetch_names_the_fix(tmp_path: Path) -> None:
    with pytest.raises(models.ModelUnavailableError) as info:
        models.ensure_models(tmp_path / "empty", allow_fetch=False)
    message = str(info.value)
    assert "gesture-daemon models fetch" in message and "--hand-model" in message


@pytest.mark.netns
def test_offline_fetch_gives_one_clear_error(netns, tmp_path: Path) -> None:
    """No network at all (a fresh namespace has only lo): one error line naming the fix."""
    cache = tmp_path / "models"
    code = (
        "import sys; from gesture_teleop.daemon.perception import models as m\n"
        "try:\n"
        f"    m.ensure_models({str(cache)!r})\n"
        "except m.ModelUnavailableError as e:\n"
        "    print(e); sys.exit(3)\n"
    )
    proc = netns.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        check=False,
        timeout=120,
        env={"PATH": "/usr/bin:/bin", "HOME": str(tmp_path), "PIP_NO_CACHE_DIR": "1"},
    )
    assert proc.returncode == 3, proc.stderr[-2000:]
    assert "could not download mediapipe==0.10.21" in proc.stdout
    assert "gesture-daemon models fetch" in proc.stdout and "--hand-model" in proc.stdout
    assert not any(p.suffix == ".task" for p in cache.iterdir())


def test_normalization_metadata_round_trip(wheel: Path) -> None:
    with zipfile.ZipFile(wheel) as archive:
        palm = archive.read(LITE_PALM)
    assert not models.has_normalization_metadata(palm)
    patched = models.add_normalization_metadata(palm, 0.0, 255.0, "palm_detection_lite")
    assert models.has_normalization_metadata(patched)
    with pytest.raises(models.ModelError, match="already has"):
        models.add_normalization_metadata(patched, 0.0, 255.0, "again")


def test_explicit_task_files_are_checked(tmp_path: Path) -> None:
    cached = models.ensure_models()
    parser = argparse.ArgumentParser()
    models.add_model_arguments(parser)
    # An official-layout .task given by path is used as is, without touching the cache.
    hand_copy = tmp_path / "hand_landmarker.task"
    pose_copy = tmp_path / "pose_landmarker_full.task"
    shutil.copy(cached.hand, hand_copy)
    shutil.copy(cached.pose, pose_copy)
    args = parser.parse_args(
        ["--hand-model", str(hand_copy), "--pose-model", str(pose_copy), "--models-dir", "/nope"]
    )
    assert models.models_from_args(args) == models.ModelPaths(hand_copy, pose_copy)
    args = parser.parse_args(
        ["--hand-model", str(hand_copy), "--no-fetch", "--models-dir", "/nope"]
    )
    assert models.models_from_args(args, need_pose=False).hand == hand_copy
    # The typed call the daemon makes from its config, without a Namespace: the same answers.
    explicit = {"hand_model": hand_copy, "models_dir": "/nope"}
    assert models.resolve_models(**explicit, pose_model=pose_copy) == models.ModelPaths(
        hand_copy, pose_copy
    )
    alone = models.resolve_models(**explicit, allow_fetch=False, need_pose=False)
    assert alone == models.ModelPaths(
        hand_copy, Path("/nope", models.BUNDLES["pose_full"].filename)
    )
    with pytest.raises(models.ModelUnavailableError, match=r"hand_detector\.tflite"):
        models.resolve_models(hand_model=pose_copy, pose_model=pose_copy)
    # The wrong kind of bundle, or not a bundle at all: clear errors.
    args = parser.parse_args(["--hand-model", str(pose_copy)])
    with pytest.raises(models.ModelUnavailableError, match=r"hand_detector\.tflite"):
        models.models_from_args(args)
    junk = tmp_path / "junk.task"
    junk.write_text("nope")
    with pytest.raises(models.ModelUnavailableError, match=r"not a MediaPipe \.task"):
        models.models_from_args(parser.parse_args(["--hand-model", str(junk)]))


def test_models_command(
    wheel: Path, built_cache: Path, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    from gesture_teleop.daemon.cli import main

    assert main(["models", "verify", "--models-dir", str(tmp_path / "empty")]) == 1
    cache = _copy_cache(built_cache, tmp_path / "cli-models")
    assert main(["models", "fetch", "--models-dir", str(cache)]) == 0  # verified: no download
    assert main(["models", "verify", "--models-dir", str(cache)]) == 0
    bad = _tampered(wheel, tmp_path, LITE_PALM)
    assert main(["models", "fetch", "--models-dir", str(cache), "--wheel", str(bad)]) == 1
    assert "sha256 mismatch" in capsys.readouterr().err
    assert main(["models", "verify", "--models-dir", str(cache)]) == 0  # still intact


def test_stale_temp_folder_of_a_killed_fetch_is_removed(
    wheel: Path, built_cache: Path, tmp_path: Path
) -> None:
    cache = _copy_cache(built_cache, tmp_path / "models")
    stale = cache / ".fetch-killed"
    stale.mkdir()
    (stale / "half.whl").write_bytes(b"partial download")
    with pytest.raises(models.ModelIntegrityError):  # fails fast, after the clean-up
        models.fetch_models(cache, wheel=_tampered(wheel, tmp_path, LITE_PALM))
    assert not stale.exists()
    assert models.cached_models_ok(cache)
