"""ik_path and fk_path on a pose path that crosses a parallel (type-II) singularity: what each
one's type2_crossing says, and why fk_path's cannot flag the crossings of ik_path."""

import inspect

import numpy as np
import pytest

import jaxik


def _crossing_path():
    """The circle of mode 7 (with an orientation swing) that crosses det A = 0 four times."""
    robot = jaxik.Manipulator.paper()
    t = np.linspace(0, 2 * np.pi, 400)
    pose = np.stack([0.5 + 0.15 * np.cos(t), 0.3 + 0.15 * np.sin(t), 0.3 * np.sin(2 * t)], -1)
    return robot, pose, 7


@pytest.mark.slow
def test_fk_path_stays_on_its_side_of_the_fold_where_ik_path_crosses():
    """ik_path flags each sign change of det A along the poses (checked against
    jaxik.singularity); fk_path of its joint path returns a pose path whose det A never changes
    sign, so it flags nothing, and at every sample ik_path flags, fk_path refuses the sample or
    is in the other assembly mode (a pose other than the one the joints came from)."""
    robot, pose, mode = _crossing_path()
    jp = jaxik.ik_path(robot, pose, mode)
    assert np.all(np.asarray(jp.valid))
    det_ik = np.asarray(jaxik.singularity(robot, jp.q, *pose.T).det_a)
    flagged = np.flatnonzero(np.asarray(jp.type2_crossing))
    assert np.array_equal(flagged, 1 + np.flatnonzero(np.sign(det_ik[1:]) != np.sign(det_ik[:-1])))
    assert len(flagged) == 4, flagged

    pp = jaxik.fk_path(robot, jp.q, pose[0])
    ok = np.asarray(pp.converged)
    assert not np.asarray(pp.type2_crossing).any()
    fk_pose = np.asarray(pp.pose)[ok]
    det_fk = np.asarray(jaxik.singularity(robot, np.asarray(jp.q)[ok], *fk_pose.T).det_a)
    assert np.all(det_fk > 0) and det_ik[0] > 0, det_fk.min()          # one side of det A = 0 throughout
    elsewhere = np.zeros(len(pose), bool)
    elsewhere[ok] = np.max(np.abs(fk_pose - pose[ok]), -1) > 1e-6
    assert np.all(~ok[flagged] | elsewhere[flagged])
    assert elsewhere.any() and not ok[flagged].all()                     # both happen on this path
    assert np.allclose(fk_pose[:100], pose[ok][:100], atol=1e-10)         # before the fold: the same poses


def test_both_docstrings_say_how_the_crossing_flags_relate():
    for doc, other in ((inspect.getdoc(jaxik.fk_path), "ik_path"), (jaxik.PosePath.__doc__, "ik_path"),
                       (inspect.getdoc(jaxik.ik_path), "fk_path"), (jaxik.JointPath.__doc__, "fk_path")):
        assert f":func:`{other}`" in doc, doc
    for doc in (inspect.getdoc(jaxik.fk_path), inspect.getdoc(jaxik.ik_path), jaxik.JointPath.__doc__):
        assert "touches the fold" in " ".join(doc.split()), doc
