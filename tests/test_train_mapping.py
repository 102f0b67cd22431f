"""The network trainer (lipmotion.train): the gradient it hands L-BFGS, the fit, the order of the
training versions; and tools/train_mapping.py, which trains the shipped networks with it."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import train_mapping as tm

from lipmotion.train import MLP


def _problem(n=400, n_in=7, seed=0):
    rng = np.random.default_rng(seed)
    x = rng.standard_normal((n, n_in)).astype(np.float32)
    y = (1 / (1 + np.exp(-x[:, :4] @ rng.standard_normal((4, 4))))).astype(np.float32)
    return x, y, np.array([1.0, 0.7, 0.5, 0.7], np.float32)


def test_loss_gradient_matches_finite_differences():
    x, y, sw = _problem()
    net = MLP(x.shape[1], 5, 4, seed=3)
    w = net.w + 0.1 * np.random.default_rng(1).standard_normal(net.w.size)
    _, grad = net.loss(w, x, y, sw)
    eps = 1e-3
    for i in np.random.default_rng(2).choice(w.size, 25, replace=False):
        step = np.zeros_like(w)
        step[i] = eps
        numeric = (net.loss(w + step, x, y, sw)[0] - net.loss(w - step, x, y, sw)[0]) / (2 * eps)
        assert abs(numeric - grad[i]) <= 2e-3 * max(1.0, abs(grad[i])) + 1e-5, (i, numeric, grad[i])


def test_fit_lowers_the_loss_and_is_deterministic():
    x, y, sw = _problem()
    a, b = MLP(x.shape[1], 6, 4, seed=5), MLP(x.shape[1], 6, 4, seed=5)
    before = a.loss(a.w, x, y, sw)[0]
    res = a.fit(x.astype(np.float64), y, sw)
    b.fit(x, y, sw)
    assert res.fun < 0.3 * before
    np.testing.assert_array_equal(a.w, b.w)


def test_a_frame_with_zero_weight_on_a_target_does_not_train_it():
    """Per-frame loss weights (one row per frame): a target weighted 0 on a frame does not count."""
    x, y, sw = _problem()
    per_frame = np.tile(sw, (x.shape[0], 1))
    per_frame[::2] = [0.0, 0.7, 0.5, 0.0]  # every second frame: no openness or closure loss
    other = y.copy()
    other[::2, 0] = 1.0 - other[::2, 0]  # other openness targets on those frames
    other[::2, 3] = 0.5
    net = MLP(x.shape[1], 5, 4, seed=3)
    a, ga = net.loss(net.w, x, y, per_frame.astype(np.float32))
    b, gb = net.loss(net.w, x, other, per_frame.astype(np.float32))
    assert a == b and np.array_equal(ga, gb)
    c, _ = net.loss(net.w, x, other, sw)  # with the same weights everywhere they count
    assert c != a


def test_a_grown_networks_gradient_matches_finite_differences_and_spares_the_frozen_outputs():
    """MLP with free_outputs: the gradient of the added units over a frozen network's
    pre-activations is right, and is 0 for the outputs that stay the frozen network's."""
    x, y, sw = _problem()
    offset = np.random.default_rng(4).standard_normal((x.shape[0], 4)).astype(np.float32)
    net = MLP(x.shape[1], 3, 4, seed=3, free_outputs=[True, False, True, True])
    w = net.w + 0.1 * np.random.default_rng(1).standard_normal(net.w.size)
    _, grad = net.loss(w, x, y, sw, offset)
    _, _, gw2, gb2 = net.unpack(grad)
    assert not gw2[:, 1].any() and gb2[1] == 0 and gw2[:, 0].any()
    eps = 1e-3
    for i in np.random.default_rng(2).choice(3 * x.shape[1] + 3, 15, replace=False):  # w1, b1
        step = np.zeros_like(w)
        step[i] = eps
        numeric = (net.loss(w + step, x, y, sw, offset)[0]
                   - net.loss(w - step, x, y, sw, offset)[0]) / (2 * eps)
        assert abs(numeric - grad[i]) <= 2e-3 * max(1.0, abs(grad[i])) + 1e-5, (i, numeric, grad[i])


@pytest.fixture(scope="module")
def sample_items():
    from lipmotion.audio import ANALYSIS_RATE, load, sample_path
    from lipmotion.features import analyze
    from lipmotion.mapping.phones import frame_targets
    from lipmotion.train import Item

    f = analyze(load(sample_path(), rate=ANALYSIS_RATE))
    phones = [(0.0, 0.5, "AA"), (0.5, 0.6, "P"), (0.6, 1.2, "UW"), (1.2, 1.3, "M"),
              (1.3, f.duration, "IY")]
    return [Item("sample", f, frame_targets(phones, f.times, labels="arpabet"), phones, True)]


def test_a_grown_network_keeps_its_base_and_the_frozen_outputs(sample_items):
    """grow_network: the base's units stay (base_network gives the base back, to the bit of its
    outputs), the rounding output is the base's on any input, and the grown outputs move."""
    from lipmotion.mapping.model import default_model
    from lipmotion.train import NetworkSettings, base_network, grow_network

    base = default_model("causal")
    grown = grow_network(sample_items, base, "causal", {},
                         NetworkSettings(grow_units=3, max_iter=15))
    assert grown.w1.shape == (base.w1.shape[0], base.w1.shape[1] + 3)
    x = np.random.default_rng(0).standard_normal((50, base.w1.shape[0])) * base.in_std + base.in_mean
    again = base_network(grown)
    np.testing.assert_array_equal(again.forward(x), base.forward(x))
    plain = base_network(base_network(base))  # a network that was not grown: itself
    assert base_network(plain) is plain and "base" not in plain.meta
    np.testing.assert_allclose(grown.forward(x)[:, 1], base.forward(x)[:, 1], atol=1e-6)
    assert np.abs(grown.forward(x)[:, 0] - base.forward(x)[:, 0]).max() > 1e-4
    assert grown.meta["base"]["hidden"] == base.w1.shape[1] and grown.meta["grown"]["units"] == 3


def test_the_natural_speechs_closures_are_out_of_the_fit(sample_items):
    """NetworkSettings.natural_weights: with its closure weight 0, a natural recording's closure
    targets do not change the fit (the same network whatever they are)."""
    import dataclasses

    from lipmotion.mapping.model import default_model
    from lipmotion.train import NetworkSettings, grow_network

    it = sample_items[0]
    other = it._replace(targets=dataclasses.replace(it.targets, closure=~it.targets.closure))
    settings = NetworkSettings(grow_units=3, max_iter=5)
    base = default_model("causal")
    a = grow_network([it], base, "causal", {}, settings)
    b = grow_network([other], base, "causal", {}, settings)
    np.testing.assert_array_equal(a.w2, b.w2)
    c = grow_network([other._replace(natural=False)], base, "causal", {}, settings)
    assert not np.array_equal(a.w2, c.w2)


# --- the order and seeds of the training versions (the shipped frames depend on them) ----------

def _utterance(name: str, seconds: float = 0.3, rate: int = 16000):
    from lipmotion.train import Utterance

    x = (0.1 * np.random.default_rng(len(name)).standard_normal(int(seconds * rate))).astype(np.float32)
    return Utterance(name, x, rate, [(0.0, seconds, "AA")], "v", "")


def test_every_version_keeps_its_place_and_seed():
    """Each utterance, then its condition variants (seeded 1000 * seed + 10 * i + v), natural
    speech with fewer; then the speed versions of the others, every third clean: adding an
    utterance at the end leaves the earlier ones' variants as they were."""
    from lipmotion.train.conditions import SPEED_FACTORS, conditions, speed_perturb, versions

    utts = [(_utterance("a"), "espeak"), (_utterance("so:b"), "arpabet"), (_utterance("c"), "arpabet")]
    out = list(versions(utts, seed=7, natural=lambda name: name.startswith("so:")))
    assert [u.name for u, _ in out] == [
        "a", "a~0", "a~1", "so:b", "so:b~0", "c", "c~0", "c~1",
        "a@1.12", "c@1.12", "a@1.24", "c@1.24"]
    assert [labels for _, labels in out] == ["espeak"] * 3 + ["arpabet"] * 5 + [
        "espeak", "arpabet", "espeak", "arpabet"]
    by_name = {u.name: u for u, _ in out}
    a, c = utts[0][0], utts[2][0]
    np.testing.assert_array_equal(by_name["a~1"].samples, conditions(a.samples, a.rate, 7001))
    np.testing.assert_array_equal(by_name["so:b~0"].samples,
                                  conditions(utts[1][0].samples, 16000, 7010))
    np.testing.assert_array_equal(by_name["c~0"].samples, conditions(c.samples, c.rate, 7020))
    fast = speed_perturb(a, SPEED_FACTORS[0])
    np.testing.assert_array_equal(by_name["a@1.12"].samples, fast.samples)  # (0 + 0) % 3: clean
    assert by_name["a@1.12"].rate == fast.rate == 17920 and by_name["a@1.12"].phones == fast.phones
    np.testing.assert_array_equal(  # utterance 2, factor 0: a condition variant seeded 7022
        by_name["c@1.12"].samples, conditions(c.samples, fast.rate, 7022))
    longer = list(versions(utts + [(_utterance("d"), "arpabet")], seed=7))
    assert [u.name for u, _ in longer][:9] == [u.name for u, _ in out][:3] + [
        "so:b", "so:b~0", "so:b~1", "c", "c~0", "c~1"]  # not natural here: two variants
    np.testing.assert_array_equal(longer[1][0].samples, out[1][0].samples)


def test_the_developer_script_describes_its_corpora():
    """corpus_meta: the built-in corpora, then the --corpus folders (named by folder)."""
    saved = tm.BUILTIN, tm.CORPORA
    try:
        tm.BUILTIN, tm.CORPORA = False, (Path("/data/my corpus"),)
        assert tm.corpus_meta() == {
            "script": "tools/train_mapping.py",
            "corpus": "aligned corpus my corpus (lipmotion.train) (+2 recording-condition "
                      "variants each, + speed-perturbed versions)",
            "languages": [], "voices": [], "sets": ["corpus:my corpus"]}
        tm.BUILTIN = True
        meta = tm.corpus_meta()
        assert meta["corpus"].startswith("tools/espeak_corpus.py train + train-extra sets")
        assert meta["sets"][:2] == ["train", "train-extra"] and meta["sets"][-1] == "corpus:my corpus"
        assert "fr" in meta["languages"] and "m1" in meta["voices"]
    finally:
        tm.BUILTIN, tm.CORPORA = saved


def test_training_refuses_a_bad_corpus_before_building_anything(tmp_path, monkeypatch, capsys):
    for name in ("BUILTIN", "CORPORA", "PHONE_MAP"):
        monkeypatch.setattr(tm, name, getattr(tm, name))
    (tmp_path / "c").mkdir()
    (tmp_path / "c" / "u.phones").write_text("0 1 AA\n")  # no audio beside it
    out = tmp_path / "out"
    assert tm.main(["--corpus", str(tmp_path / "c"), "--out-dir", str(out)]) == 2
    err = capsys.readouterr().err
    assert "no recording with an alignment" in err and err.count("\n") == 1
    assert not out.exists()
    with pytest.raises(SystemExit):  # argparse: --check retrains the shipped files only
        tm.main(["--check", "--corpus", str(tmp_path / "c")])
    with pytest.raises(SystemExit):
        tm.main(["--no-builtin"])
    assert tm.BUILTIN and tm.CORPORA == ()


def test_check_tells_a_rerun_from_another_model():
    """--check's criterion: the same network passes; a visibly different mapping does not."""
    import dataclasses

    from lipmotion.mapping import default_model

    shipped = default_model("offline")
    deg, r = tm.jaw_difference(shipped, shipped, "offline")
    assert deg == 0.0 and r == pytest.approx(1.0)
    for shift in (0.3, 1.0):  # the openness a little or much wider, everywhere
        other = dataclasses.replace(shipped, b2=shipped.b2 + shift * np.eye(shipped.b2.size)[0])
        deg, r = tm.jaw_difference(other, shipped, "offline")
        assert deg > tm.CHECK_JAW_DEG or r < tm.CHECK_JAW_R, (shift, deg, r)


def test_speechocean_dev_speakers_are_held_out_of_training():
    """24 dev speakers, six of each group (women, girls, men, boys), never among the trained ones."""
    so = tm.speechocean_corpus
    if not so.available():
        pytest.skip(f"{so.CORPUS_DIR} not found")
    info = so.speakers()
    dev, train = so.set_speakers("dev"), so.set_speakers("train")
    assert len(dev) >= 20 and not set(dev) & set(train) and len(dev) + len(train) == len(info)
    groups = {(info[s][0], info[s][1] <= so.CHILD_MAX_AGE) for s in dev}
    assert groups == {("f", True), ("f", False), ("m", True), ("m", False)}
    assert so.dev_speakers() == dev  # the same split every time
    assert tm.natural_recording(so.NAME_PREFIX + dev[0] + "/x~0")
    assert not tm.natural_recording("mb-us1_03~0")


def test_the_closure_readout_is_fitted_on_the_natural_speech_only(sample_items):
    """fit_closure_readout: None without natural speech; fitted on it, the read-out rises in the
    p/b/m (its target) and maps onto the closure output's range, and the model file keeps it."""
    import dataclasses

    from lipmotion.mapping.model import FrameModel, default_model
    from lipmotion.train.fit import READOUT_OFFSETS, fit_closure_readout

    base = default_model("causal")
    it = sample_items[0]
    assert fit_closure_readout(base, [it._replace(natural=False)]) is None
    ro = fit_closure_readout(base, sample_items)
    assert ro.offsets == READOUT_OFFSETS and ro.depth == 6
    assert np.all(np.diff(ro.rank_from) >= 0) and np.all(np.diff(ro.rank_to) >= 0)
    from lipmotion.mapping.mapper import model_inputs

    x, loud = model_inputs(it.features, base)
    h = base.hidden(x)
    got = ro(np.vstack([np.repeat(h[:1], ro.depth, axis=0), h]))
    assert got.shape == (h.shape[0],) and got.min() >= ro.rank_to[0] and got.max() <= ro.rank_to[-1]
    sound = loud > 0
    pbm = it.targets.closure & sound
    assert got[pbm].mean() > got[sound & ~it.targets.closure].mean() + 0.05
    again = FrameModel.from_dict(dataclasses.replace(base, closure_readout=ro).to_dict())
    np.testing.assert_allclose(again.closure_readout.weights, ro.weights, rtol=1e-6)  # 7 digits
    assert again.closure_readout.offsets == ro.offsets


def test_a_bad_closure_readout_is_refused_with_the_models_name():
    from lipmotion.errors import LipmotionError
    from lipmotion.mapping.model import FrameModel, default_model

    d = default_model("offline").to_dict()
    assert "closure_readout" in d and "closure_readout" not in default_model("causal").to_dict()
    ro = d["closure_readout"]
    for key, value in (("offsets", [-6, -4, -2, 2]), ("weights", [0.0, 1.0]),
                       ("rank_from", ro["rank_from"][::-1])):
        bad = dict(d, closure_readout=dict(ro, **{key: value}))
        with pytest.raises(LipmotionError, match="mine.json: not a valid lipmotion frame model"):
            FrameModel.from_dict(bad, source="mine.json")
