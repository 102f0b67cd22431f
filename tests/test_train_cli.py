"""``lipmotion train``: a model folder from a user's aligned speech, for ``--model``."""

from __future__ import annotations

import sys

import numpy as np
import pytest
import soundfile as sf

from lipmotion.cli import main as cli
from lipmotion.mapping import load_model, map_features
from lipmotion.mapping.model import MODEL_FILES

TEXTS = ("Bob made a map of the moon.", "We sew blue wool coats.", "Papa bought a lamp.")


@pytest.fixture(scope="module")
def corpus(tmp_path_factory):
    """Three espeak-ng sentences as a user's aligned folder: WAV + MFA-style TextGrid (two) or a
    .phones file (one), labelled in espeak-ng's phoneme mnemonics, with a phone map to ARPAbet."""
    import espeak_corpus
    from praatio import textgrid

    from lipmotion.transcript.align import espeak_to_arpabet

    d = tmp_path_factory.mktemp("my corpus")
    labels = set()
    for i, text in enumerate(TEXTS):
        x, rate, phones = espeak_corpus.synthesize_fresh(text, voice="en-us+m3")
        x = np.concatenate([np.zeros(rate // 4), x, np.zeros(rate // 4)]).astype(np.float32)
        phones = [(s + 0.25, e + 0.25, lab) for s, e, lab in phones if lab != "sil"]
        labels |= {lab for _, _, lab in phones}
        sf.write(d / f"s{i}.wav", x, rate)
        if i == 2:
            (d / "s2.phones").write_text("".join(f"{s:.4f} {e:.4f} {lab}\n" for s, e, lab in phones))
            continue
        tg = textgrid.Textgrid()
        tg.addTier(textgrid.IntervalTier("phones", phones, 0.0, x.size / rate))
        tg.save(str(d / f"s{i}.TextGrid"), format="long_textgrid", includeBlankSpaces=True)
    phone_map = d.parent / f"{d.name}.tsv"
    phone_map.write_text("".join(f"{lab}\t{espeak_to_arpabet([lab])[0]}\n" for lab in sorted(labels)),
                         encoding="utf-8")
    return d, phone_map


@pytest.fixture(scope="module")
def model_dir(corpus, tmp_path_factory):
    """``lipmotion train`` on the corpus, both networks, a short fit."""
    d, phone_map = corpus
    out = tmp_path_factory.mktemp("trained") / "my_model"
    assert cli(["train", "--corpus", str(d), "--phone-map", str(phone_map), "-o", str(out),
                "--max-iter", "60"]) == 0
    return out


def test_the_trained_folder_is_a_model_for_every_mode(corpus, model_dir):
    """Both networks, each learning the corpus's speech, with what they were trained on."""
    from lipmotion.audio import ANALYSIS_RATE, load
    from lipmotion.features import analyze
    from lipmotion.mapping.phones import frame_targets
    from lipmotion.train import SPEED_FACTORS, load_folder, read_phone_map

    d, phone_map = corpus
    assert sorted(p.name for p in model_dir.iterdir()) == sorted(MODEL_FILES.values())
    assert not [p for p in model_dir.parent.iterdir() if p.name.startswith(".")]  # no temporary
    for mode in MODEL_FILES:
        model = load_model(model_dir, mode)
        assert model.meta["script"] == "lipmotion train" and model.meta["mode"] == mode
        assert model.meta["sets"] == [f"corpus:{d.name}"] and model.meta["voices"] == []
        assert model.meta["recordings"] == 3 * (1 + 2 + len(SPEED_FACTORS))
        assert model.meta["max_iter"] == 60 and model.meta["seed"] == 7
        assert set(model.vowel_prototypes) == set("aeiou")  # the shipped calibration reference
    # it fits the speech it was trained on: the jaw follows the phones' openness
    model = load_model(model_dir, "offline")
    for u in load_folder(d, read_phone_map(phone_map)):
        f = analyze(load(d / (u.name.split(":", 1)[1] + ".wav"), rate=ANALYSIS_RATE))
        jaw = map_features(f, mode="offline", model=model).jaw_angle
        assert np.corrcoef(jaw, frame_targets(u.phones, f.times).openness)[0, 1] > 0.5, u.name


def test_grow_adds_units_to_the_shipped_networks(corpus, tmp_path):
    """--grow: each network is the shipped one with 16 units more, which base_network takes back
    out; rounding stays the shipped network's; the corpus's speech moves the jaw nearer its
    phones' openness than the shipped mapping does."""
    from lipmotion.audio import ANALYSIS_RATE, load
    from lipmotion.features import analyze
    from lipmotion.mapping.model import default_model
    from lipmotion.mapping.phones import frame_targets
    from lipmotion.train import base_network, load_folder, read_phone_map

    d, phone_map = corpus
    out = tmp_path / "grown"
    assert cli(["train", "--corpus", str(d), "--phone-map", str(phone_map), "-o", str(out),
                "--grow", "--max-iter", "40"]) == 0
    rng = np.random.default_rng(0)
    for mode in MODEL_FILES:
        grown, shipped = load_model(out, mode), default_model(mode)
        assert grown.w1.shape[1] == shipped.w1.shape[1] + 16
        x = rng.standard_normal((40, shipped.w1.shape[0])) * shipped.in_std + shipped.in_mean
        np.testing.assert_array_equal(base_network(grown).forward(x), shipped.forward(x))
        np.testing.assert_allclose(grown.forward(x)[:, 1], shipped.forward(x)[:, 1], atol=1e-6)
    grown, shipped = load_model(out, "offline"), default_model("offline")
    r = {}
    for name, model in (("grown", grown), ("shipped", shipped)):
        r[name] = np.mean([np.corrcoef(map_features(f, mode="offline", model=model).jaw_angle,
                                       frame_targets(u.phones, f.times).openness)[0, 1]
                           for u in load_folder(d, read_phone_map(phone_map))
                           for f in [analyze(load(d / (u.name.split(":", 1)[1] + ".wav"),
                                                  rate=ANALYSIS_RATE))]])
    assert r["grown"] > r["shipped"], r


def test_analyze_maps_with_the_trained_folder(corpus, model_dir, tmp_path):
    wav = corpus[0] / "s0.wav"
    a, b, c = tmp_path / "a.csv", tmp_path / "b.csv", tmp_path / "c.csv"
    assert cli(["analyze", str(wav), "-o", str(a), "--model", str(model_dir)]) == 0
    assert cli(["analyze", str(wav), "-o", str(b)]) == 0
    assert cli(["analyze", str(wav), "-o", str(c), "--model", str(model_dir), "--mode", "causal"]) == 0
    assert a.read_text() != b.read_text() and c.read_text() != a.read_text()


def test_one_mode_into_an_existing_folder_keeps_the_other(corpus, model_dir, tmp_path, capsys):
    """--mode offline replaces only offline_model.json; the progress names the corpus."""
    import shutil

    d, phone_map = corpus
    out = tmp_path / "m"
    shutil.copytree(model_dir, out)
    causal = (out / MODEL_FILES["causal"]).read_bytes()
    assert cli(["train", "--corpus", str(d), "--phone-map", str(phone_map), "-o", str(out),
                "--mode", "offline", "--max-iter", "5", "--seed", "3"]) == 0
    printed = capsys.readouterr().out
    assert f"{d}: 3 aligned recordings" in printed and f"use it with --model {out}" in printed
    assert (out / MODEL_FILES["causal"]).read_bytes() == causal
    offline = load_model(out, "offline")
    assert offline.meta["seed"] == 3 and offline.meta["max_iter"] == 5
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m"]


def _bad_corpora(tmp_path, corpus):
    """(arguments, what the one-line error says) for inputs that cannot be trained on."""
    empty = tmp_path / "empty"
    empty.mkdir()
    sf.write(empty / "u.wav", np.zeros(8000, np.float32), 16000)  # audio, nothing beside it
    broken = tmp_path / "broken"
    broken.mkdir()
    sf.write(broken / "u.wav", np.zeros(8000, np.float32), 16000)
    (broken / "u.TextGrid").write_text("not a textgrid")
    good, phone_map = corpus
    return {
        "missing folder": (["--corpus", str(tmp_path / "none")], "no such folder"),
        "no aligned recording": (["--corpus", str(empty)], "no recording with an alignment"),
        "unreadable TextGrid": (["--corpus", str(broken)], "not a readable TextGrid"),
        "labels not ARPAbet": (["--corpus", str(good)], "labels that are not ARPAbet"),
        "missing phone map": (["--corpus", str(good), "--phone-map", str(tmp_path / "x.tsv")],
                              "no such phone map"),
        "output is a file": (["--corpus", str(good), "--phone-map", str(phone_map), "-o",
                              str(broken / "u.TextGrid")], "is a file"),
        "output folder's parent missing": (["--corpus", str(good), "-o", str(tmp_path / "a" / "b")],
                                           "does not exist"),
    }


@pytest.mark.parametrize("case", ["missing folder", "no aligned recording", "unreadable TextGrid",
                                  "labels not ARPAbet", "missing phone map", "output is a file",
                                  "output folder's parent missing"])
def test_bad_input_is_one_line_and_leaves_nothing(corpus, tmp_path, capsys, case):
    work = tmp_path / "work"
    work.mkdir()
    args, message = _bad_corpora(work, corpus)[case]
    out = tmp_path / "model"
    if "-o" not in args:
        args = args + ["-o", str(out)]
    before = sorted(p.name for p in tmp_path.iterdir())
    assert cli(["train", *args, "--max-iter", "1"]) == 1
    err = capsys.readouterr().err
    assert err.startswith("lipmotion train: error: ") and message in err, err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # no model folder, no temporary


def test_missing_extras_are_named(corpus, tmp_path, capsys, monkeypatch):
    """Without praatio a TextGrid corpus is a one-line error naming the extra."""
    monkeypatch.setitem(sys.modules, "praatio", None)  # import praatio -> ImportError
    d, phone_map = corpus
    assert cli(["train", "--corpus", str(d), "--phone-map", str(phone_map),
                "-o", str(tmp_path / "m")]) == 1
    err = capsys.readouterr().err
    assert 'pip install "lipmotion[train]"' in err and err.count("\n") == 1
    assert not (tmp_path / "m").exists()


@pytest.mark.parametrize("args, message", [
    (["--max-iter", "0"], "--max-iter 0: use 1 or more"),
    (["--seed", "-1"], "--seed -1: use 0 or more"),
])
def test_bad_settings_are_usage_errors(corpus, tmp_path, capsys, args, message):
    assert cli(["train", "--corpus", str(corpus[0]), "-o", str(tmp_path / "m"), *args]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "m").exists()


def test_a_failed_write_leaves_no_half_written_folder(tmp_path, monkeypatch):
    """The files are written to a temporary folder beside the output and renamed at the end."""
    from lipmotion.errors import LipmotionError
    from lipmotion.mapping import default_model
    from lipmotion.mapping.model import FrameModel
    from lipmotion.train import write_models

    models = {mode: default_model(mode) for mode in MODEL_FILES}
    real_save = FrameModel.save
    calls = []

    def save_then_fail(self, path):
        calls.append(path)
        if len(calls) == 2:
            raise OSError(28, "No space left on device")
        real_save(self, path)

    monkeypatch.setattr(FrameModel, "save", save_then_fail)
    with pytest.raises(LipmotionError, match="cannot write it"):
        write_models(models, tmp_path / "m")
    assert list(tmp_path.iterdir()) == []
    monkeypatch.setattr(FrameModel, "save", real_save)
    files = write_models(models, tmp_path / "m")
    assert sorted(files) == sorted(MODEL_FILES) and list(tmp_path.iterdir()) == [tmp_path / "m"]
    assert load_model(tmp_path / "m", "causal").w1.shape == default_model("causal").w1.shape


def test_the_help_defaults_are_the_shipped_settings():
    from lipmotion.cli import train as train_cli
    from lipmotion.train import NetworkSettings

    assert (train_cli.DEFAULT_SEED, train_cli.DEFAULT_MAX_ITER) == (
        NetworkSettings().seed, NetworkSettings().max_iter)
