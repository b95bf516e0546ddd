"""policies.recognition: the paper's two-stage k-NN (k = 3, Euclidean), its file format and its errors."""

from __future__ import annotations

import zipfile

import numpy as np
import pytest

from policies import recognition as R


def _data(rng: np.random.Generator, n_per: int = 10, spread: float = 1.0):
    """Three geometries whose posture centres are 10 deg apart, each in two stiffnesses 2 N/mm apart in
    k_rel; grasp-to-grasp scatter ``spread`` [deg, N/mm]."""
    x, g, s = [], [], []
    for gi, geo in enumerate(("cyl50", "cyl70", "sph65")):
        centre = 20.0 + 10.0 * gi + np.arange(9)
        for stiff, k in (("rigid", 4.2), ("soft6", 2.2)):
            for _ in range(n_per):
                ang = centre + rng.normal(0.0, spread, 9)
                x.append(np.concatenate([ang, [k + rng.normal(0.0, 0.1 * spread)]]))
                g.append(geo)
                s.append(stiff)
    return np.array(x), g, s


def test_feature_vector_is_nine_angles_and_the_mean_k_rel_over_channels_with_a_distal_contact():
    f = R.feature_vector(np.arange(9.0), [4.0, 2.0, np.nan, 3.0, 3.0])
    assert f.shape == (len(R.FEATURES),) == (10,)
    assert np.array_equal(f[:9], np.arange(9.0)) and f[9] == pytest.approx(3.0)
    with pytest.raises(ValueError, match="nine|9"):
        R.feature_vector(np.arange(8.0), [1.0] * 5)
    with pytest.raises(ValueError, match="k_rel"):
        R.feature_vector(np.arange(9.0), [np.nan] * 5)


def test_separable_geometries_and_stiffnesses_are_recognised_exactly_in_5_fold_cv():
    x, g, s = _data(np.random.default_rng(0))
    cv = R.cross_validate(x, g, s)
    assert cv["geometry_accuracy"] == 1.0
    for geo, st in cv["stiffness"].items():
        assert st["accuracy"] == 1.0 and st["n"] == 20
        assert np.trace(np.array(st["confusion"])) == 20


@pytest.mark.parametrize("seed", range(5))
def test_folds_keep_every_object_in_training_so_few_grasps_per_object_still_separate(seed):
    # 3 grasps per object, 3 folds: each training fold must hold 2 grasps of every object, or the k = 3 vote
    # of the stiffness stage is outvoted by the other stiffness (folds stratified by geometry alone can leave
    # one grasp of an object in training)
    x, g, s = _data(np.random.default_rng(seed), n_per=3)
    cv = R.cross_validate(x, g, s, folds=3, seed=seed)
    assert cv["geometry_accuracy"] == 1.0
    assert all(st["accuracy"] == 1.0 for st in cv["stiffness"].values())


def test_geometry_uses_the_posture_only_and_stiffness_the_k_rel_only():
    x, g, s = _data(np.random.default_rng(1), spread=0.2)
    r = R.ObjectRecognizer().fit(x, g, s)
    probe = x[0].copy()  # a cyl50 rigid grasp
    probe[9] = 2.2  # soft k_rel: the geometry must not change, the stiffness must
    pg, ps = r.predict(probe)
    assert pg[0] == "cyl50" and ps[0] == "soft6"
    probe[:9] += 20.0  # the sph65 posture, soft k_rel
    pg, ps = r.predict(probe)
    assert pg[0] == "sph65" and ps[0] == "soft6"


def test_k_is_three_euclidean_as_the_paper():
    x, g, s = _data(np.random.default_rng(2))
    r = R.ObjectRecognizer().fit(x, g, s)
    assert r.geometry_.n_neighbors == 3 and r.geometry_.metric == "euclidean"


def test_save_load_round_trip_predicts_the_same(tmp_path):
    x, g, s = _data(np.random.default_rng(3), spread=3.0)
    r = R.ObjectRecognizer().fit(x, g, s)
    p = r.save(tmp_path / "rec.zip")
    r2 = R.load(p)
    probe = _data(np.random.default_rng(4), spread=3.0)[0]
    assert all(np.array_equal(a, b) for a, b in zip(r.predict(probe), r2.predict(probe)))


def test_missing_corrupt_and_other_version_files_raise_a_clear_error(tmp_path):
    with pytest.raises(R.RecognitionFileError, match="no recognizer file"):
        R.load(tmp_path / "none.zip")
    bad = tmp_path / "bad.zip"
    bad.write_bytes(b"not a zip")
    with pytest.raises(R.RecognitionFileError, match="not a readable"):
        R.load(bad)
    x, g, s = _data(np.random.default_rng(5))
    p = R.ObjectRecognizer().fit(x, g, s).save(tmp_path / "rec.zip")
    import json
    for field, value, match in (("version", R.VERSION + 1, "version"), ("format", "other", "not"),
                                ("features", ["a"], "features")):
        with zipfile.ZipFile(p) as z:
            header, data = json.loads(z.read("header.json")), z.read("data.npz")
        header[field] = value
        q = tmp_path / f"{field}.zip"
        with zipfile.ZipFile(q, "w") as z:
            z.writestr("header.json", json.dumps(header))
            z.writestr("data.npz", data)
        with pytest.raises(R.RecognitionFileError, match=match):
            R.load(q)


def test_bad_inputs_are_refused():
    r = R.ObjectRecognizer()
    with pytest.raises(RuntimeError):
        r.predict(np.zeros(10))
    with pytest.raises(ValueError, match="shape"):
        r.fit(np.zeros((5, 9)), ["a"] * 5, ["b"] * 5)
    with pytest.raises(ValueError, match="labels"):
        r.fit(np.zeros((5, 10)), ["a"] * 4, ["b"] * 5)
