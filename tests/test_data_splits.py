"""Split files of both styles and the rule-based split builder."""
import numpy as np
import pytest

from ganvo_lite.data import splits
from ganvo_lite.data.splits import SplitEntry

D2 = "2011_09_26/2011_09_26_drive_0002_sync"


def test_parse_both_styles():
    assert splits.parse_split_line("2011_09_26/2011_09_26_drive_0002_sync 0000000069 l") == SplitEntry(D2, "0000000069", "l")
    assert splits.parse_split_line("2011_09_26/2011_09_26_drive_0002_sync 0000000069 r").side == "r"
    assert splits.parse_split_line("2011_09_26/2011_09_26_drive_0002_sync 69") == SplitEntry(D2, "0000000069", "l")
    assert splits.parse_split_line("2011_09_26/2011_09_26_drive_0002_sync/image_02/data/0000000069.png") == \
        SplitEntry(D2, "0000000069", "l")
    assert splits.parse_split_line("2011_09_26/2011_09_26_drive_0002_sync/image_03/data/0000000069.png").side == "r"
    # SfMLearner prepared-folder lines: drive folder + camera suffix, then the frame
    assert splits.parse_split_line("2011_09_26_drive_0002_sync_02 0000000012") == SplitEntry(D2, "0000000012", "l")
    assert splits.parse_split_line("2011_09_26_drive_0002_sync_03 0000000012").side == "r"


def test_normalise_drive():
    for name in ("2011_09_26_drive_0002_sync", "2011_09_26/2011_09_26_drive_0002_sync", "2011_09_26_drive_0002_sync_02"):
        assert splits.normalise_drive(name) == D2
    with pytest.raises(ValueError, match="not a KITTI raw drive"):
        splits.normalise_drive("2011_09_26/2011_09_28_drive_0002_sync")  # date folder disagrees


def test_read_hand_written_split(tmp_path):
    p = tmp_path / "eigen_test_files.txt"
    p.write_text("2011_09_26/2011_09_26_drive_0002_sync 0000000069 l\n\n"
                 "2011_09_26/2011_09_26_drive_0002_sync/image_02/data/0000000054.png\n"
                 "2011_09_28/2011_09_28_drive_0001_sync 0000000005 l\n")
    e = splits.read_split(p)
    assert [x.frame for x in e] == ["0000000069", "0000000054", "0000000005"]
    assert splits.drives_of(e) == [D2, "2011_09_28/2011_09_28_drive_0001_sync"]
    assert e[2].date == "2011_09_28" and e[2].folder == "2011_09_28_drive_0001_sync"
    assert e[0].image_path(tmp_path) == tmp_path / D2 / "image_02" / "data" / "0000000069.png"


def test_write_split_styles(tmp_path):
    e = [SplitEntry(D2, "0000000069", "l"), SplitEntry(D2, "0000000070", "r")]
    splits.write_split(tmp_path / "a.txt", e)
    assert (tmp_path / "a.txt").read_text() == (
        "2011_09_26/2011_09_26_drive_0002_sync 0000000069 l\n2011_09_26/2011_09_26_drive_0002_sync 0000000070 r\n")
    splits.write_split(tmp_path / "b.txt", e, style="sfmlearner")
    assert (tmp_path / "b.txt").read_text().splitlines()[1] == \
        "2011_09_26/2011_09_26_drive_0002_sync/image_03/data/0000000070.png"
    assert splits.read_split(tmp_path / "b.txt") == e


def test_read_split_checks_frames_exist(tmp_path):
    img = tmp_path / D2 / "image_02" / "data"
    img.mkdir(parents=True)
    (img / "0000000001.png").write_bytes(b"")
    p = tmp_path / "s.txt"
    p.write_text(f"{D2} 0000000001 l\n")
    assert len(splits.read_split(p, root=tmp_path)) == 1
    assert splits.list_drives(tmp_path) == [D2]
    assert splits.entries_for_drives(tmp_path, [D2]) == [SplitEntry(D2, "0000000001", "l")]


def test_build_split_keeps_test_drives_out():
    drives = [f"2011_09_26_drive_{i:04d}_sync" for i in range(1, 21)]
    test = ["2011_09_26/2011_09_26_drive_0002_sync", "2011_09_26_drive_0007_sync"]  # two spellings
    s = splits.build_split(drives + ["2011_09_26/2011_09_26_drive_0002_sync"], test, val_fraction=0.2, seed=3)
    assert s["test"] == [D2, "2011_09_26/2011_09_26_drive_0007_sync"]
    assert not set(s["test"]) & (set(s["train"]) | set(s["val"]))
    assert len(s["val"]) == round(0.2 * 18) == 4 and len(s["train"]) == 14
    assert not set(s["train"]) & set(s["val"])
    assert sorted(s["train"] + s["val"] + s["test"]) == sorted({splits.normalise_drive(d) for d in drives})
    assert splits.build_split(drives, test, 0.2, seed=3) == s  # deterministic
    others = [splits.build_split(drives, test, 0.2, seed=k)["val"] for k in range(5)]
    assert len({tuple(v) for v in others}) > 1  # the seed matters
    assert len(splits.build_split(drives[:3], [], 0.1, 0)["val"]) == 1  # at least one val drive


def test_odometry_test_drives_known():
    # the pose benchmark's test sequences come from these raw drives (odometry devkit)
    assert splits.ODOMETRY_TO_RAW["09"] == "2011_09_30/2011_09_30_drive_0033_sync"
    assert splits.ODOMETRY_TO_RAW["10"] == "2011_09_30/2011_09_30_drive_0034_sync"
    assert len(splits.ODOMETRY_TO_RAW) == 11 and np.all([splits.normalise_drive(d) == d for d in splits.ODOMETRY_TO_RAW.values()])
