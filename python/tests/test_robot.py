"""vcmap.Robot: constructors go through the C++ parser; properties; errors name the key."""
import re

import numpy as np
import pytest

import vcmap

PAPER_DICT = {
    "name": "paper robot (RA-L 2021, Table II)",
    "rod": {"diameter": "0.37mm", "E": "50GPa", "nu": 0.33},
    "segments": [
        {"length": "43mm", "rod_total_length": "543mm",
         "rods": {"pitch_radius": "0.85mm", "angles": ["0deg", "90deg", "180deg", "270deg"]}},
        {"length": "25mm", "rod_total_length": "568mm",
         "rods": {"pitch_radius": "0.85mm", "angles": ["45deg", "135deg", "225deg", "315deg"]}},
    ],
    "stem": {"bending_stiffness_rel_rod": 42.7, "feed": "0mm"},
    "end_effector_length": "10mm",
    "base_rotation": "0deg",
}


def test_version():
    assert re.match(r"^\d+\.\d+\.\d+$", vcmap.__version__)
    assert isinstance(vcmap.git_revision, str) and vcmap.git_revision


def test_paper_properties(paper):
    assert paper.num_segments == 2
    assert paper.rods == [4, 4]
    assert paper.total_rods == 8
    assert paper.num_unknowns == 6 + 2 * 2
    np.testing.assert_array_equal(paper.segment_lengths, [0.043, 0.025])
    np.testing.assert_array_equal(paper.rod_total_lengths, [0.543, 0.568])
    assert paper.end_effector_length == 0.01
    assert paper.flexible_length == pytest.approx(0.068, abs=1e-15)
    assert paper.rods_balanced
    seg = paper.segments[0]
    # rods on the pitch circle, in the cross-section plane
    np.testing.assert_allclose(np.linalg.norm(seg["rod_positions"][:, :2], axis=1), 0.85e-3, rtol=1e-12)
    np.testing.assert_array_equal(seg["rod_positions"][:, 2], 0)
    # read-only
    with pytest.raises(AttributeError):
        paper.num_segments = 3


def test_yaml_file_dict_and_round_trip_agree(paper, source_dir):
    from_file = vcmap.Robot.from_yaml(source_dir / "configs" / "paper_robot.yaml")
    from_dict = vcmap.Robot.from_dict(PAPER_DICT)
    assert from_file.to_yaml() == paper.to_yaml()
    assert from_dict.to_yaml() == paper.to_yaml()
    again = vcmap.Robot.from_yaml_string(paper.to_yaml())
    assert again.to_yaml() == paper.to_yaml()
    # SI floats and unit strings give the same robot
    si = dict(PAPER_DICT, rod={"diameter": 0.37e-3, "E": 50e9, "nu": 0.33})
    assert vcmap.Robot.from_dict(si).to_yaml() == paper.to_yaml()


def test_robot_argument_forms(paper, source_dir):
    path = str(source_dir / "configs" / "paper_robot.yaml")
    ref = vcmap.fk(paper, theta=[0.5, 0.2]).tip_position
    for robot in (None, path, PAPER_DICT):
        np.testing.assert_array_equal(vcmap.fk(robot, theta=[0.5, 0.2]).tip_position, ref)
    with pytest.raises(TypeError):
        vcmap.fk(42, theta=[0.5, 0.2])


def _strip_location(msg):
    # "SOURCE:LINE: key PATH: rest" -> "key PATH: rest"
    return re.sub(r"^.*?:\d+: ", "", msg)


def test_from_dict_errors_name_the_key(tmp_path):
    bad = {k: v for k, v in PAPER_DICT.items()}
    bad["segments"] = [dict(PAPER_DICT["segments"][0]), dict(PAPER_DICT["segments"][1])]
    bad["segments"][1]["length"] = "-25mm"
    with pytest.raises(ValueError) as e:
        vcmap.Robot.from_dict(bad)
    assert "segments[1].length" in str(e.value)
    assert isinstance(e.value, vcmap.InputError)

    typo = dict(PAPER_DICT)
    typo["end_efector_length"] = typo.pop("end_effector_length")
    with pytest.raises(ValueError) as e:
        vcmap.Robot.from_dict(typo)
    assert "end_efector_length" in str(e.value) and "end_effector_length" in str(e.value)


def test_from_dict_messages_equal_the_file_parser(tmp_path):
    """The same mistake in a file and in a dict gives the same message (after FILE:LINE)."""
    text = """rod: {diameter: 0.37mm, E: 50GPa}
segments:
  - length: 43 parsecs
    rod_total_length: 543mm
    rods: {pitch_radius: 0.85mm, count: 4}
"""
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(ValueError) as from_file:
        vcmap.Robot.from_yaml(path)
    d = {"rod": {"diameter": "0.37mm", "E": "50GPa"},
         "segments": [{"length": "43 parsecs", "rod_total_length": "543mm",
                       "rods": {"pitch_radius": "0.85mm", "count": 4}}]}
    with pytest.raises(ValueError) as from_dict:
        vcmap.Robot.from_dict(d)
    assert str(from_file.value).startswith(str(path) + ":3: key segments[0].length")
    assert str(from_dict.value).startswith("dict:")
    assert _strip_location(str(from_file.value)) == _strip_location(str(from_dict.value))


def test_from_yaml_message_equals_cli(tmp_path, cli):
    import subprocess
    path = tmp_path / "bad.yaml"
    path.write_text("rod: {diameter: 0.37mm, E: 50GPa}\nsegments: []\n")
    with pytest.raises(ValueError) as e:
        vcmap.Robot.from_yaml(path)
    p = subprocess.run([cli, "fk", "--robot", str(path)], capture_output=True, text=True)
    assert p.returncode == 2
    assert str(e.value) in p.stderr


def test_docstrings_with_units():
    for f in (vcmap.fk, vcmap.stiffness, vcmap.ik, vcmap.disks, vcmap.fk_batch, vcmap.ik_batch):
        doc = f.__doc__
        assert doc and "[m]" in doc and "[rad]" in doc, f.__name__
    for cls in (vcmap.Robot, vcmap.FkResult, vcmap.StiffnessResult, vcmap.IkResult, vcmap.DisksResult):
        assert cls.__doc__ and len(cls.__doc__) > 100, cls.__name__
