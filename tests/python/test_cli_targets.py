"""The targets CSV of gplvm-ik solve: by position without a header, by the
columns' names (in any order) with one; every bad file one clear line."""

import numpy as np
import pytest

from gplvm_ik import Skeleton, load_bvh
from gplvm_ik.cli import CommandError, main
from gplvm_ik.cli.targets import read_targets
from gplvm_ik.goals import Goals

HAND_HEAD = Goals(("right_hand", "head"), ("head",))


def _write(path, rows, header=None):
    lines = ([",".join(header)] if header else []) + [",".join(f"{v:.17g}" for v in r) for r in rows]
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.fixture
def table(rng):
    """Five frames of right_hand x, y, z, head x, y, z, head qw, qx, qy, qz."""
    t = rng.normal(size=(5, 10))
    t[:, 6:] /= np.linalg.norm(t[:, 6:], axis=1, keepdims=True)
    return t


def test_the_columns_are_named_after_the_goals():
    assert HAND_HEAD.columns == ("right_hand_x", "right_hand_y", "right_hand_z", "head_x", "head_y", "head_z",
                                 "head_qw", "head_qx", "head_qy", "head_qz")


def test_a_header_in_another_order_reads_as_the_headerless_file(tmp_path, table):
    plain_targets, plain_q = read_targets(str(_write(tmp_path / "plain.csv", table)), HAND_HEAD)
    np.testing.assert_array_equal(plain_targets, table[:, :6].reshape(5, 2, 3))
    np.testing.assert_array_equal(plain_q["head"], table[:, 6:])
    order = np.random.default_rng(3).permutation(10)
    names = [HAND_HEAD.columns[k].upper() if k % 2 else HAND_HEAD.columns[k] for k in order]  # any case
    targets, q = read_targets(str(_write(tmp_path / "named.csv", table[:, order], [f" {n} " for n in names])),
                              HAND_HEAD)
    np.testing.assert_array_equal(targets, plain_targets)
    np.testing.assert_array_equal(q["head"], plain_q["head"])


def test_one_effector_may_leave_its_name_out_and_comments_are_skipped(tmp_path, table):
    path = tmp_path / "t.csv"
    path.write_text("# from the tracker\nz,x,y\n" + "\n".join(f"{r[2]},{r[0]},{r[1]}" for r in table[:, :3]) + "\n\n")
    targets, q = read_targets(str(path), Goals())
    np.testing.assert_array_equal(targets[:, 0], table[:, :3])
    assert q is None


@pytest.mark.parametrize("text, message", [
    ("right_hnd_x,right_hand_y,right_hand_z\n1,2,3\n",
     "unknown column 'right_hnd_x' in the header (did you mean 'right_hand_x'?); the columns for these goals are "
     "right_hand_x, right_hand_y, right_hand_z"),
    ("frame,right_hand_x,right_hand_y,right_hand_z\n0,1,2,3\n", "unknown column 'frame' in the header;"),
    ("right_hand_x,right_hand_y\n1,2\n", "the header has no column right_hand_z"),
    ("x,right_hand_x,y,z\n1,2,3,4\n", "the header names column right_hand_x twice"),
    ("x,y,z\n", "has a header but no rows of targets"),
    ("# nothing\n", "has no rows of targets"),
    ("1,2\n", "must have 3 columns (x, y, z per effector: right_hand); it has 2"),
    ("x,y,z\n1,2,3\n1,2\n", "line 3: 2 values; the header names 3"),
    ("1,2,3\n4,abc,6\n", "line 2, column right_hand_y: 'abc' is not a finite number"),
    ("1,2,x3\n", "line 1, column right_hand_z: 'x3' is not a finite number"),  # a typo, not a header
    ("1,nan,3\n", "line 1, column right_hand_y: 'nan' is not a finite number"),
])
def test_a_bad_file_gets_one_clear_line(tmp_path, text, message):
    path = tmp_path / "t.csv"
    path.write_text(text)
    with pytest.raises(CommandError) as info:
        read_targets(str(path), Goals())
    assert str(info.value).startswith(str(path)) and message in str(info.value), str(info.value)
    assert "\n" not in str(info.value)


def test_solve_reads_a_header_file_as_the_headerless_one(catch_model_file, catch_files, tmp_path, capsys):
    skeleton = Skeleton.load(catch_model_file.with_suffix(".skel"))
    Y = load_bvh(catch_files[3]).to_features().Y[:4]
    table = np.hstack([skeleton.effector_positions(Y, "right_hand"), skeleton.effector_positions(Y, "head"),
                       skeleton.effector_orientations(Y, "head")])
    order = [8, 3, 0, 9, 5, 1, 6, 2, 4, 7]
    _write(tmp_path / "plain.csv", table)
    _write(tmp_path / "named.csv", table[:, order], [HAND_HEAD.columns[k] for k in order])
    for name in ("plain", "named"):
        assert main(["solve", "--model", str(catch_model_file), "--targets", str(tmp_path / f"{name}.csv"),
                     "--effectors", "right_hand,head", "--orientation", "head", "--out", str(tmp_path / f"s_{name}"),
                     "--quiet"]) == 0
    assert (tmp_path / "s_named.csv").read_text() == (tmp_path / "s_plain.csv").read_text()
    _write(tmp_path / "bad.csv", table[:, order], [HAND_HEAD.columns[k] for k in order[:-1]] + ["head_qv"])
    assert main(["solve", "--model", str(catch_model_file), "--targets", str(tmp_path / "bad.csv"), "--effectors",
                 "right_hand,head", "--orientation", "head", "--out", str(tmp_path / "s_bad"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "unknown column 'head_qv' in the header (did you mean 'head_qw'?)" in err, err
    assert not list(tmp_path.glob("s_bad*"))
