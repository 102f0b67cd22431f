"""tools/train_mapping.py's network trainer: the gradient it hands L-BFGS, and the fit."""

from __future__ import annotations

import numpy as np
import pytest
import train_mapping as tm


def _problem(n=400, n_in=7, seed=0):
    rng = np.random.default_rng(seed)
    x = rng.standard_normal((n, n_in)).astype(np.float32)
    y = (1 / (1 + np.exp(-x[:, :4] @ rng.standard_normal((4, 4))))).astype(np.float32)
    return x, y, np.array([1.0, 0.7, 0.5, 0.7], np.float32)


def test_loss_gradient_matches_finite_differences():
    x, y, sw = _problem()
    net = tm.MLP(x.shape[1], 5, 4, seed=3)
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
    a, b = tm.MLP(x.shape[1], 6, 4, seed=5), tm.MLP(x.shape[1], 6, 4, seed=5)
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
    net = tm.MLP(x.shape[1], 5, 4, seed=3)
    a, ga = net.loss(net.w, x, y, per_frame.astype(np.float32))
    b, gb = net.loss(net.w, x, other, per_frame.astype(np.float32))
    assert a == b and np.array_equal(ga, gb)
    c, _ = net.loss(net.w, x, other, sw)  # with the same weights everywhere they count
    assert c != a


# --- training on your own aligned speech (tools/aligned_corpus.py) ------------------------------

@pytest.fixture(scope="module")
def own_corpus(tmp_path_factory):
    """Three sentences of Festival's kal (recorded diphones, ARPAbet phone times) as a user's
    aligned folder: WAV + MFA-style TextGrid, and one with a .phones file."""
    import festival_corpus as fc
    import soundfile as sf
    from praatio import textgrid

    if not fc.festival_available() or "kal" not in fc.installed_voices():
        pytest.skip("needs festival and festvox-kallpc16k")
    texts = ("Bob made a map of the moon.", "We sew blue wool coats.", "Papa bought a lamp.")
    requests = [fc.Request(f"s{i}", "kal", t) for i, t in enumerate(texts)]
    d = tmp_path_factory.mktemp("my corpus")
    for rq, (x, rate, phones) in zip(requests, fc.synthesize(requests), strict=True):
        x = np.concatenate([np.zeros(rate // 4, np.float32), x, np.zeros(rate // 4, np.float32)])
        phones = [(s + 0.25, e + 0.25, lab) for s, e, lab in phones]
        sf.write(d / f"{rq.name}.wav", x, rate)
        if rq.name == "s2":
            (d / "s2.phones").write_text("".join(f"{s:.4f} {e:.4f} {lab}\n" for s, e, lab in phones))
            continue
        tg = textgrid.Textgrid()
        tg.addTier(textgrid.IntervalTier("phones", [p for p in phones if p[2] != "sil"], 0.0,
                                         x.size / rate))
        tg.save(str(d / f"{rq.name}.TextGrid"), format="long_textgrid", includeBlankSpaces=True)
    return d


def test_a_mapping_trained_on_your_own_corpus_alone_drives_the_cli(own_corpus, tmp_path,
                                                                    monkeypatch, capsys):
    """--corpus DIR --no-builtin: no Debian voice corpus is built; the model learns the folder's
    speech, records what it was trained on, and `lipmotion analyze --model` uses it."""
    from lipmotion.audio import ANALYSIS_RATE, load
    from lipmotion.cli import main as cli
    from lipmotion.features import analyze
    from lipmotion.mapping import load_model, map_features
    from lipmotion.mapping.phones import frame_targets

    for name in ("BUILTIN", "CORPORA", "PHONE_MAP"):  # main() sets them; put them back after
        monkeypatch.setattr(tm, name, getattr(tm, name))
    monkeypatch.setattr(tm, "MAX_ITER", 60)
    monkeypatch.setattr(tm, "HIDDEN", 8)
    monkeypatch.setattr(tm, "CALIBRATION_VOICES", ("en-us+m1",))
    out = tmp_path / "model"
    assert tm.main(["--corpus", str(own_corpus), "--no-builtin", "--mode", "offline",
                    "--out-dir", str(out)]) == 0
    assert "3 aligned recordings" in capsys.readouterr().out
    assert sorted(p.name for p in out.iterdir()) == ["offline_model.json"]
    model = load_model(out)
    assert model.meta["sets"] == [f"corpus:{own_corpus.name}"] and model.meta["voices"] == []
    assert model.meta["recordings"] == 3 * (1 + 2 + len(tm.SPEED_FACTORS))
    # it fits the speech it was trained on: the jaw follows the phones' openness
    import aligned_corpus

    for u in aligned_corpus.load_folder(own_corpus):
        f = analyze(load(own_corpus / (u.name.split(":", 1)[1] + ".wav"), rate=ANALYSIS_RATE))
        jaw = map_features(f, mode="offline", model=model).jaw_angle
        assert np.corrcoef(jaw, frame_targets(u.phones, f.times).openness)[0, 1] > 0.5, u.name
    # and the CLI maps with it (a folder: its file for the mode), not with the shipped network
    wav = own_corpus / "s0.wav"
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    assert cli(["analyze", str(wav), "-o", str(a), "--model", str(out)]) == 0
    assert cli(["analyze", str(wav), "-o", str(b)]) == 0
    assert a.read_text() != b.read_text()
    assert cli(["analyze", str(wav), "-o", str(a), "--model", str(out), "--mode", "causal"]) == 1
    assert "holds no default_model.json" in capsys.readouterr().err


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
        other = dataclasses.replace(shipped, b2=shipped.b2 + np.array([shift, 0.0, 0.0, 0.0]))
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
