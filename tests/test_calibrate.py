"""Speaker profiles: calibration from vowel recordings, round trip, broken files."""

from __future__ import annotations

import dataclasses
import json

import espeak_corpus
import numpy as np
import pytest

from lipmotion.audio import resample
from lipmotion.cli import main
from lipmotion.errors import LipmotionError
from lipmotion.mapping import Profile, load_profile, map_features
from lipmotion.mapping.calibrate import calibrate


@pytest.fixture(scope="module")
def vowel_files(tmp_path_factory):
    """Sustained vowels of a held-out voice, quiet (-20 dB), with a little silence around."""
    d = tmp_path_factory.mktemp("vowels")
    files = {}
    for v, (s, rate) in espeak_corpus.held_vowels("en-us+f5").items():
        x = s * 0.1 + np.random.default_rng(0).standard_normal(s.size) * 1e-4
        espeak_corpus.write_wav(d / f"{v}.wav", x, rate)
        files[v] = d / f"{v}.wav"
    return files


def test_calibrate_from_vowels(vowel_files):
    p = calibrate({v: str(f) for v, f in vowel_files.items()}, name="f5")
    assert p.name == "f5"
    assert -50 < p.speech_db < -20
    assert p.cepstrum_scale.shape == (12,)
    # held vowels scaled onto the training voices' held vowels: a voice like theirs, so neither
    # clipped (0.5) nor far from theirs (0.50-0.88, median 0.76, tools/train_mapping.py)
    assert np.all((p.cepstrum_scale > 0.55) & (p.cepstrum_scale < 1.0))
    # what made the mapping worse is not written (calibrate.py): the recordings' own noise floor
    # and a cepstral-mean estimate
    assert p.noise_floor_db is None and p.cepstrum_mean is None
    assert set(p.vowels) == set(espeak_corpus.HELD_VOWEL_TEXTS)


def test_a_profile_from_a_quieter_room_keeps_the_pauses_at_rest(vowel_files):
    """The noise floor is each recording's own, whatever room a profile was made in."""
    from lipmotion.audio import Audio
    from lipmotion.features import analyze

    profile = dataclasses.replace(calibrate(vowel_files), noise_floor_db=-95.0)  # a silent booth
    rng = np.random.default_rng(3)
    s, rate, _ = espeak_corpus.synthesize_fresh("maybe my brother will bake some bread", voice="en-us+f5")
    pad = np.zeros(int(1.5 * rate))
    x = np.concatenate([pad, 0.3 * s, pad])
    x = x + rng.standard_normal(x.size) * 10 ** (-55 / 20)  # this room: noise at -55 dBFS
    f = analyze(Audio(resample(x, rate, 11025), 11025))
    for p in (profile, None):
        jaw = map_features(f, profile=p).jaw_angle
        lead_in = f.times < 1.3
        assert np.all(jaw[lead_in] == 0.0), p  # at rest before the first word
        assert jaw.max() > 3.0  # and the speech still opens the mouth


def test_one_vowel_gives_level_but_no_scaling(vowel_files):
    p = calibrate({"a": vowel_files["a"]})
    assert p.speech_db is not None and p.cepstrum_scale is None


def test_profile_round_trip_and_use(tmp_path, vowel_files):
    p = calibrate({v: f for v, f in vowel_files.items()})
    path = p.save(tmp_path / "p.json")
    q = load_profile(path)
    assert q.to_dict() == p.to_dict()
    data = json.loads(path.read_text())
    assert data["format"] == "lipmotion-profile" and data["version"] == 1
    assert path.stat().st_size < 4000  # small
    from lipmotion.audio import load
    from lipmotion.features import analyze

    f = analyze(load(vowel_files["a"]))
    with_profile = map_features(f, profile=load_profile(path))
    assert with_profile.jaw_angle.max() > 3.0
    # a quiet speaker's level is known from the first frame: no slow start
    assert with_profile.jaw_angle.max() >= 0.8 * map_features(f).jaw_angle.max()


@pytest.mark.parametrize("content, message", [
    ("{", "not valid JSON"),
    ("[]", "JSON object"),
    ('{"format": "something-else", "version": 1}', "not a lipmotion speaker profile"),
    ('{"format": "lipmotion-profile"}', "version"),
    ('{"format": "lipmotion-profile", "version": 99}', "newer"),
    ('{"format": "lipmotion-profile", "version": 1, "gains": {"open": 9}}', "gains.open"),
    ('{"format": "lipmotion-profile", "version": 1, "gains": {"wide": 1}}', "unknown gain"),
    ('{"format": "lipmotion-profile", "version": 1, "jaw_max_deg": "big"}', "jaw_max_deg"),
    ('{"format": "lipmotion-profile", "version": 1, "jaw_max_deg": true}', "jaw_max_deg"),
    ('{"format": "lipmotion-profile", "version": 1, "cepstrum": {"mean": [1, 2]}}', "cepstrum.mean"),
    ('{"format": "lipmotion-profile", "version": 1, "cepstrum": {"scale": [9,9,9,9,9,9,9,9,9,9,9,9]}}',
     "cepstrum.scale"),
    ('{"format": "lipmotion-profile", "version": 1, "level": {"speech_db": -60, '
     '"noise_floor_db": -20}}', "noise_floor_db"),
])
def test_broken_profiles_are_refused_clearly(tmp_path, content, message):
    path = tmp_path / "bad.json"
    path.write_text(content)
    with pytest.raises(LipmotionError, match=message) as exc:
        load_profile(path)
    assert str(path) in str(exc.value) and "\n" not in str(exc.value)


def test_missing_profile_and_folder(tmp_path):
    with pytest.raises(LipmotionError, match="no such profile"):
        load_profile(tmp_path / "nope.json")
    with pytest.raises(LipmotionError, match="folder"):
        load_profile(tmp_path)


def test_minimal_profile_is_the_default():
    p = Profile.from_dict({"format": "lipmotion-profile", "version": 1})
    assert p.gains == {"open": 1.0, "round": 1.0, "spread": 1.0} and p.cepstrum_scale is None


def test_bad_calibration_input(tmp_path, vowel_files):
    with pytest.raises(LipmotionError, match="unknown calibration vowel"):
        calibrate({"x": vowel_files["a"]})
    with pytest.raises(LipmotionError, match="at least one"):
        calibrate({})
    silent = tmp_path / "silent.wav"
    espeak_corpus.write_wav(silent, np.zeros(22050), 22050)
    with pytest.raises(LipmotionError, match="silent"):
        calibrate({"a": silent})


def test_cli_calibrate(tmp_path, vowel_files, capsys):
    out = tmp_path / "me.json"
    args = ["calibrate", "-o", str(out), "--name", "me"]
    for v, f in vowel_files.items():
        args += ["--vowel", f"{v}={f}"]
    assert main(args) == 0
    assert load_profile(out).name == "me"
    assert "wrote" in capsys.readouterr().out
    assert main(["calibrate", "-o", str(tmp_path / "x.json"), "--vowel", "a"]) == 1
    assert "VOWEL=FILE" in capsys.readouterr().err
    assert main(["calibrate", "-o", str(tmp_path / "x.json")]) == 1
    assert main(["calibrate", "-o", str(tmp_path / "x.json"), "--vowel",
                 f"a={tmp_path / 'missing.wav'}"]) == 1
    err = capsys.readouterr().err
    assert "missing.wav" in err and "Traceback" not in err
    assert not (tmp_path / "x.json").exists()
