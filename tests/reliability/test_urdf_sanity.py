"""Issue 13, class 2: URDFs that load but make no sense are refused with exit 2 and one line,
and the C++ parser prints nothing of its own.

A URDF is checked in Python before Pinocchio's parser reads it (finite numbers, non-zero
axes of moving joints, at most 100 movable joints), the parser's stderr is captured into the
message, and the chain it builds is checked (a joint at least, limits in order, a length, no
mimic joint on it). Each case is the issue's, then generated variants of its class.
"""

from __future__ import annotations

import re

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fps_qp.errors import UrdfError
from fps_qp.robot import Robot
from fps_qp.urdf import planar_chain_urdf

from .helpers import CS2, assert_one_line_error, cli, write_config

FIXED_ONLY = ('<?xml version="1.0"?>\n<robot name="still"><link name="base_link"/>'
              '{joints}<link name="tip"/></robot>\n')


def _run_urdf(tmp_path, text: str, capfd, via_set: bool = False) -> str:
    """``fps-qp run`` on a config naming this URDF (or ``--set robot.urdf=``): exit 2, one
    line, nothing written and nothing printed by the C++ parser. Returns the line."""
    urdf = tmp_path / "arm.urdf"
    urdf.write_text(text)
    out = tmp_path / "out"
    if via_set:
        argv = ["run", str(CS2), "--set", f"robot.urdf={urdf}", "--set", "robot.initial_q_deg=null"]
    else:
        argv = ["run", str(write_config(tmp_path, {"robot": {"urdf": "arm.urdf"}, "scene": {"goal": [0.1, 0.1]}}))]
    capfd.readouterr()
    code, stdout, err = cli([*argv, "--out", str(out), "--quiet"])
    printed = capfd.readouterr()
    assert printed.err == "" and printed.out == "", printed        # nothing from the C++ side
    assert_one_line_error(code, err, "robot.urdf: ")
    assert not out.exists() and stdout == ""
    return err


def _chain(links: int = 5, length: float = 0.067) -> str:
    return planar_chain_urdf(links, length, 100.0)


def _joint_block(text: str, index: int) -> tuple[int, int]:
    """The character span of joint ``index`` (1-based) of a generated chain."""
    start = text.index(f'<joint name="joint{index}"')
    return start, text.index("</joint>", start)


# -- the cases ---------------------------------------------------------------------

def test_zero_length_links_are_refused(tmp_path, capfd) -> None:
    text = re.sub(r'<origin xyz="[0-9.]+ 0 0"', '<origin xyz="0 0 0"', _chain())
    assert "zero length" in _run_urdf(tmp_path, text, capfd)


def test_a_chain_with_no_joints_is_refused(tmp_path, capfd) -> None:
    joint = '<joint name="tip_joint" type="fixed"><parent link="base_link"/><child link="tip"/>' \
            '<origin xyz="0.1 0 0"/></joint>'
    assert "no movable joint on the chain to 'tip'" in _run_urdf(tmp_path, FIXED_ONLY.format(joints=joint), capfd)


def test_a_joint_with_lower_above_upper_is_refused(tmp_path, capfd) -> None:
    text = _chain().replace('lower="-1.7453292519943295" upper="1.7453292519943295"', 'lower="1.0" upper="-1.0"', 1)
    assert "joint 'joint1' has its lower limit 1 above its upper limit -1" in _run_urdf(tmp_path, text, capfd)


def test_a_mimic_joint_on_the_chain_is_refused(tmp_path, capfd) -> None:
    start, end = _joint_block(_chain(), 2)
    text = _chain()
    text = text[:end] + '  <mimic joint="joint1" multiplier="1"/>\n  ' + text[end:]
    line = _run_urdf(tmp_path, text, capfd)
    assert "joint 'joint2' mimics 'joint1'" in line and "does not model mimic joints" in line


def test_nan_in_a_urdf_gives_one_line_and_no_parser_output(tmp_path, capfd) -> None:
    text = _chain().replace('xyz="0.067 0 0"', 'xyz="nan 0 0"', 1)
    assert "<origin xyz='nan 0 0'> of joint 'joint2' is not a finite number" in _run_urdf(tmp_path, text, capfd)


# -- generated variants --------------------------------------------------------------------

_ATTRIBUTES = [('<origin xyz="', "0 0 0"), ('<axis xyz="', "0 0 1"), ('lower="', None), ('upper="', None),
               ('effort="', "1.5"), ('velocity="', "6.0"), ('<mass value="', "0.05"), ('ixx="', "1e-6")]
_BAD = ["nan", "NaN", "-nan", "inf", "-inf", "1e999", "abc", "0x1p3q", "1,5", "nan nan nan"]


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(links=st.integers(1, 12), attribute=st.sampled_from(_ATTRIBUTES), bad=st.sampled_from(_BAD),
       which=st.integers(0, 50), via_set=st.booleans())
def test_any_non_number_in_any_numeric_attribute_is_refused(tmp_path_factory, capfd, links, attribute, bad,
                                                            which, via_set) -> None:
    text = _chain(links)
    head, _ = attribute
    starts = [m.end() for m in re.finditer(re.escape(head), text)]
    at = starts[which % len(starts)]
    close = text.index('"', at)
    text = text[:at] + bad + text[close:]
    line = _run_urdf(tmp_path_factory.mktemp("urdf"), text, capfd, via_set)
    assert "is not a finite number" in line or "is not a non-zero vector" in line


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(links=st.integers(1, 12), data=st.data())
def test_reversed_limits_on_any_joint_are_refused(tmp_path_factory, capfd, links, data) -> None:
    joint = data.draw(st.integers(1, links))
    lo = data.draw(st.floats(-3.0, 3.0))
    hi = data.draw(st.floats(-3.0, 3.0).filter(lambda v: v < lo - 1e-6))
    text = _chain(links)
    start, end = _joint_block(text, joint)
    block = re.sub(r'lower="[^"]*" upper="[^"]*"', f'lower="{lo!r}" upper="{hi!r}"', text[start:end])
    line = _run_urdf(tmp_path_factory.mktemp("urdf"), text[:start] + block + text[end:], capfd)
    assert f"joint 'joint{joint}' has its lower limit" in line


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(links=st.integers(2, 12), data=st.data())
def test_a_mimic_joint_anywhere_on_the_chain_is_refused(tmp_path_factory, capfd, links, data) -> None:
    joint = data.draw(st.integers(2, links))
    text = _chain(links)
    _, end = _joint_block(text, joint)
    text = text[:end] + f'<mimic joint="joint{joint - 1}"/>' + text[end:]
    assert f"joint 'joint{joint}' mimics" in _run_urdf(tmp_path_factory.mktemp("urdf"), text, capfd)


def test_a_mimic_joint_off_the_chain_is_allowed() -> None:
    branch = ('<joint name="finger" type="revolute"><parent link="link1"/><child link="finger_link"/>'
              '<axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/>'
              '<mimic joint="joint1"/></joint><link name="finger_link"/>')
    text = _chain(3).replace("</robot>", branch + "</robot>")
    assert Robot.from_urdf_string(text).joint_names == ["joint1", "joint2", "joint3"]


@pytest.mark.parametrize("links", [1, 2, 7, 30])
@pytest.mark.parametrize("tip", [0.0, 1e-12])
def test_an_arm_of_zero_length_is_refused_whatever_its_joint_count(links, tip) -> None:
    text = re.sub(r'<origin xyz="[0-9.e-]+ 0 0"', f'<origin xyz="{tip!r} 0 0"', _chain(links))
    with pytest.raises(UrdfError, match="has zero length"):
        Robot.from_urdf_string(text)


@pytest.mark.parametrize("fixed", [1, 2, 5])
def test_a_chain_of_fixed_joints_only_is_refused(fixed) -> None:
    names = ["base_link", *[f"l{i}" for i in range(1, fixed)], "tip"]
    joints = "".join(f'<joint name="j{i}" type="fixed"><parent link="{a}"/><child link="{b}"/>'
                     f'<origin xyz="0.05 0 0"/></joint>' for i, (a, b) in enumerate(zip(names, names[1:])))
    links = "".join(f'<link name="{n}"/>' for n in names[1:-1])
    with pytest.raises(UrdfError, match="no movable joint"):
        Robot.from_urdf_string(FIXED_ONLY.format(joints=joints + links))


@pytest.mark.parametrize("edit, fragment", [
    (lambda t: t.replace('<axis xyz="0 0 1"/>', '<axis xyz="0 0 0"/>', 1), "is not a non-zero vector"),
    (lambda t: t.replace('<axis xyz="0 0 1"/>', '<axis xyz="0 1"/>', 1), "is not a non-zero vector"),
    (lambda t: t.replace('<limit lower="-1.7453292519943295" upper="1.7453292519943295" effort="1.5" velocity="6.0"/>',
                         "", 1), "does not specify limits"),
    (lambda t: t.replace('<parent link="link1"/>', '<parent link="nolink"/>', 1), "parent link [nolink]"),
    (lambda t: t.replace('<origin xyz="0.067 0 0"', '<origin xyz="0.067 0"', 1), "does not load as URDF"),
    (lambda t: t.replace('type="revolute"', 'type="wobbly"', 1), "does not load as URDF"),
])
def test_what_the_cpp_parser_refuses_is_one_line_with_its_reason(tmp_path, capfd, edit, fragment) -> None:
    assert fragment in _run_urdf(tmp_path, edit(_chain()), capfd)


@pytest.mark.parametrize("entities", [
    '<!DOCTYPE robot [<!ENTITY a "aaaaaaaaaa">]>',
    '<!DOCTYPE robot [<!ENTITY a "aaaaaaaaaa"><!ENTITY b "&a;&a;&a;&a;&a;&a;&a;&a;&a;&a;">'
    '<!ENTITY c "&b;&b;&b;&b;&b;&b;&b;&b;&b;&b;"><!ENTITY d "&c;&c;&c;&c;&c;&c;&c;&c;&c;&c;">]>',
])
def test_a_urdf_declaring_xml_entities_is_refused(tmp_path, capfd, entities) -> None:
    text = _chain().replace("<robot ", entities + "\n<robot ", 1).replace('name="link1"', 'name="link1&d;"'
                                                                           if "ENTITY d" in entities else 'name="link1"')
    assert "declares XML entities" in _run_urdf(tmp_path, text, capfd)


def test_a_urdf_larger_than_the_cap_is_refused_unread(tmp_path, capfd) -> None:
    from fps_qp.urdf import MAX_URDF_BYTES

    text = _chain().replace("</robot>", "<!--" + "x" * MAX_URDF_BYTES + "--></robot>")
    assert f"is larger than {MAX_URDF_BYTES:,} bytes" in _run_urdf(tmp_path, text, capfd)
