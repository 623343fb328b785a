"""Robot files and the optional fields of a built robot: validation, round trips, pytrees."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxik
from jaxik._manipulator import OPTIONAL, crank_angles, joint_readings


def _full_robot(rng):
    base = rng.uniform(-1, 1, (3, 2))
    return jaxik.Manipulator(
        base, rng.uniform(0.5, 1.5, 3), rng.uniform(0.5, 1.5, 3), rng.uniform(-0.3, 0.3, (3, 2)),
        joint_limits=[[-3.0, 0.5], [2.0, 4.0], [-1.0 + 2 * math.pi, 1.0 + 2 * math.pi]],
        joint_offsets=rng.uniform(-0.2, 0.2, 3), elbow_limits=[[-3, 3]] * 3,
        platform_joint_limits=[[-2.5, 2.5], [-2, 2], [0.1, 6.0]], link_width=[[0.05, 0.04]] * 3,
        torque_limits=[1.0, 2.0, 3.0], speed_limits=4.0)


def test_toml_round_trip_is_exact(tmp_path):
    rng = np.random.default_rng(7)
    robot = _full_robot(rng)
    text = robot.to_toml(tmp_path / "r.toml", comments=["first line\nsecond line"])
    assert text.startswith("# first line\n# second line\n")
    assert (tmp_path / "r.toml").read_text() == text
    back = jaxik.Manipulator.from_toml(tmp_path / "r.toml")
    for name in ("base", "crank", "coupler", "platform") + OPTIONAL:
        assert np.array_equal(np.asarray(getattr(back, name)), np.asarray(getattr(robot, name))), name
    assert back.to_toml() == robot.to_toml()
    # no temporaries left beside the file
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.toml"]


def test_symmetric_table_takes_optional_fields(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text("joint_offsets = [0.1, 0.0, -0.1]\n[symmetric]\nbase_side = 2.0\ncrank = 1.5\n"
                 "link_width = 0.02\n")
    r = jaxik.Manipulator.from_toml(f)
    assert np.allclose(r.base[1], [2.0, 0.0]) and np.allclose(r.crank, 1.5)
    assert np.array_equal(r.joint_offsets, [0.1, 0.0, -0.1]) and np.array_equal(r.link_width, np.full((3, 2), 0.02))


@pytest.mark.parametrize("text, message", [
    ("base = 1\n", "missing"),
    ("[symmetric]\nbase_side = 1.0\nwidth = 2\n", "unknown: ['width']"),
    ("joint_offsets = [0, 0, 0]\n[symmetric]\njoint_offsets = [0, 0, 0]\n", "given twice"),
    ("[symmetric]\ncrank = 'long'\n", "must hold numbers"),
    ("[symmetric]\ncrank = true\n", "must hold numbers"),
    ("[symmetric]\ntorque_limits = -1.0\n", "torque_limits must be positive"),
    ("[symmetric]\nlink_width = [[0.1, -0.1], [0, 0], [0, 0]]\n", "link_width must be >= 0"),
    ("[symmetric]\nelbow_limits = [[1, 0], [0, 1], [0, 1]]\n", "elbow_limits need lower < upper"),
    ("[symmetric]\njoint_offsets = [0, 0]\n", "joint_offsets must have shape (3,)"),
    ("[symmetric\n", "malformed TOML"),
])
def test_bad_files_name_the_problem(tmp_path, text, message):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises(ValueError, match=None) as err:
        jaxik.Manipulator.from_toml(f)
    assert message in str(err.value) and str(f) in str(err.value)


def test_missing_file_and_folder(tmp_path):
    """A missing robot file is FileNotFoundError, as a missing workspace file."""
    with pytest.raises(FileNotFoundError, match="not found"):
        jaxik.Manipulator.from_toml(tmp_path / "none.toml")
    with pytest.raises(FileNotFoundError):
        jaxik.Workspace.load(tmp_path / "none.npz")
    with pytest.raises(ValueError, match="folder"):
        jaxik.Manipulator.from_toml(tmp_path)


def test_replace_stack_and_pytree():
    rng = np.random.default_rng(3)
    robot = _full_robot(rng)
    plain = robot.replace(**{n: None for n in OPTIONAL})
    assert all(getattr(plain, n) is None for n in OPTIONAL)
    with pytest.raises(TypeError, match="unknown fields"):
        robot.replace(widths=1)
    with pytest.raises(ValueError, match="torque_limits"):
        jaxik.Manipulator.stack([robot, robot.replace(torque_limits=None)])
    both = jaxik.Manipulator.stack([robot, robot])
    assert both.link_width.shape == (2, 3, 2) and both.speed_limits.shape == (2, 3)
    leaves, tree = jax.tree_util.tree_flatten(robot)
    assert len(leaves) == 4 + len(OPTIONAL)
    # traced construction keeps the optional fields (shapes only)
    total = jax.jit(lambda r: r.replace(crank=r.crank * 2).torque_limits.sum() + r.crank.sum())(robot)
    assert np.isclose(float(total), 6.0 + float(np.sum(robot.crank)))
    assert "torque_limits=" in repr(robot) and "speed_limits=[4., 4., 4.]" in repr(robot)
    assert "joint_offsets" not in repr(plain)


def test_readings_and_crank_angles_invert():
    robot = jaxik.Manipulator.paper().replace(joint_offsets=[0.3, -3.0, 3.1])
    q = jnp.asarray(np.random.default_rng(0).uniform(-np.pi, np.pi, (50, 3)))
    back = joint_readings(robot, crank_angles(robot, q))
    d = np.asarray(back - q)
    assert np.max(np.abs(d)) < 1e-12 or np.max(np.abs(np.remainder(d + np.pi, 2 * np.pi) - np.pi)) < 1e-12
    r = np.asarray(joint_readings(robot, jnp.asarray([[np.pi, np.pi, np.pi]])))
    assert np.all((r > -np.pi) & (r <= np.pi))


def test_ik_with_offsets_and_limits_on_readings():
    """The joint limits bound the readings: with offsets, a pose whose readings are inside the
    limits is valid though its crank angles are not, and the readings are crank - offset."""
    robot = jaxik.Manipulator.paper()
    x, y, a = 0.5, 0.3, 0.1
    crank = np.asarray(jaxik.ik(robot, x, y, a, mode=0).q)          # offsets zero: crank angles
    off = np.array([0.2, -0.4, 0.6])
    shifted = robot.replace(joint_offsets=off)
    read = np.asarray(jaxik.ik(shifted, x, y, a, mode=0).q)
    assert np.allclose(np.remainder(read + off - crank + np.pi, 2 * np.pi) - np.pi, 0, atol=1e-12)
    tight = shifted.replace(joint_limits=np.stack([read - 0.01, read + 0.01], -1))
    sol = jaxik.ik(tight, x, y, a, mode=0, reasons=True)
    assert bool(sol.valid) and not np.any(np.asarray(sol.failed))
    unshifted = tight.replace(joint_offsets=None)
    sol = jaxik.ik(unshifted, x, y, a, mode=0, reasons=True)
    assert not bool(sol.valid) and np.all(np.asarray(sol.failed) == int(jaxik.Failure.JOINT_LIMIT))


def test_reach_bits_follow_the_margins():
    robot = jaxik.Manipulator.paper()
    rng = np.random.default_rng(5)
    x, y, a = rng.uniform(-1.5, 2.5, 400), rng.uniform(-1.5, 2.5, 400), rng.uniform(-np.pi, np.pi, 400)
    sol = jaxik.ik(robot, x, y, a, reasons=True)
    # reach from an independent distance computation, not from the code under test
    verts = np.stack([x, y], -1)[:, None, :] + np.einsum(
        "nij,kj->nki", np.stack([np.stack([np.cos(a), -np.sin(a)], -1), np.stack([np.sin(a), np.cos(a)], -1)], -2),
        np.asarray(robot.platform))
    d = np.linalg.norm(verts - np.asarray(robot.base), axis=-1)
    out = (d > 2 + 1e-9) | (d < -1e-9)
    inside = (d < 2 - 1e-9)
    failed = np.asarray(sol.failed)
    assert failed.shape == (400, 8, 3) and failed.dtype == np.uint8
    reach_bit = (failed & int(jaxik.Failure.REACH)) > 0
    assert np.all(reach_bit[out[:, None, :].repeat(8, 1)]) and not np.any(reach_bit[inside[:, None, :].repeat(8, 1)])
    assert np.array_equal(np.asarray(sol.valid), ~np.any(failed, -1))
    assert jaxik.failure_names(3) == ["reach", "joint limit"]


def test_angle_and_length_units(tmp_path):
    """angle_unit = "deg" reads every angle field in degrees (limits, offsets, passive limits,
    speeds per second); length_unit names the unit, survives to_toml/from_toml, replace, jit
    and stacking, and is shown in the repr; robots of different units do not stack."""
    f = tmp_path / "deg.toml"
    f.write_text('angle_unit = "deg"\nlength_unit = "mm"\n'
                 'joint_limits = [[-90, 90], [-45, 135], [0, 180]]\njoint_offsets = [1, -2, 3]\n'
                 'elbow_limits = [[10, 170], [10, 170], [10, 170]]\nspeed_limits = 180\n'
                 '[symmetric]\ncrank = 1.0\n')
    robot = jaxik.Manipulator.from_toml(f)
    np.testing.assert_allclose(robot.joint_limits, np.deg2rad([[-90, 90], [-45, 135], [0, 180]]), rtol=1e-15)
    np.testing.assert_allclose(robot.joint_offsets, np.deg2rad([1, -2, 3]), rtol=1e-15)
    np.testing.assert_allclose(robot.elbow_limits, np.deg2rad([[10, 170]] * 3), rtol=1e-15)
    np.testing.assert_allclose(robot.speed_limits, np.pi * np.ones(3), rtol=1e-15)
    assert robot.length_unit == "mm" and "length_unit='mm'" in repr(robot)
    back = tmp_path / "back.toml"
    robot.to_toml(back)
    again = jaxik.Manipulator.from_toml(back)
    assert again.to_dict() == robot.to_dict() and again.length_unit == "mm"
    assert robot.replace(crank=[1, 1, 2]).length_unit == "mm"
    assert jax.jit(lambda r: r)(robot).length_unit == "mm"
    assert jaxik.Manipulator.stack([robot, robot]).length_unit == "mm"
    with pytest.raises(ValueError, match="length units"):
        jaxik.Manipulator.stack([robot, robot.replace(length_unit=None)])
    for text, msg in (('angle_unit = "grad"\n[symmetric]\n', "angle_unit"),
                      ("length_unit = 3\n[symmetric]\n", "length_unit")):
        f.write_text(text)
        with pytest.raises(ValueError, match=msg):
            jaxik.Manipulator.from_toml(f)
    with pytest.raises(ValueError, match="length_unit"):
        jaxik.Manipulator.paper().replace(length_unit="")


@pytest.mark.parametrize("scale", [1e-13, 1e-6, 1.0, 1e6])
def test_coincident_base_points_are_relative_to_the_base(scale):
    """Base points coincide relative to the base's own size: a robot of any unit builds, links
    1e12 times the base too; two equal base points are refused at any scale."""
    jaxik.Manipulator.symmetric(base_side=scale, crank=scale, coupler=scale, platform_radius=0.3 * scale)
    jaxik.Manipulator.symmetric(base_side=scale, crank=1e12 * scale, coupler=1e12 * scale, platform_radius=0.3 * scale)
    with pytest.raises(ValueError, match="coincide"):
        jaxik.Manipulator([[0, 0], [scale, 0], [scale, 0]], scale, scale, np.zeros((3, 2)))


def test_misplaced_units_and_degrees_in_a_radian_file_are_explained(tmp_path):
    """A unit inside [symmetric] is told to move to the top; limits beyond a turn in a file
    without angle_unit are refused with the angle_unit hint."""
    f = tmp_path / "r.toml"
    f.write_text('[symmetric]\ncrank = 1.0\nangle_unit = "deg"\n')
    with pytest.raises(ValueError, match="angle_unit belongs at the top"):
        jaxik.Manipulator.from_toml(f)
    f.write_text("joint_limits = [[-90, 90], [-90, 90], [-90, 90]]\n[symmetric]\ncrank = 1.0\n")
    with pytest.raises(ValueError, match='angle_unit = "deg"'):
        jaxik.Manipulator.from_toml(f)
