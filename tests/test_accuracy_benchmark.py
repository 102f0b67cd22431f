"""benchmarks/accuracy.py: the scoring rules and the noisy dev condition that choices are made on."""

from __future__ import annotations

import accuracy
import numpy as np
import pytest
import soundfile as sf
from scipy.signal import butter, sosfilt

from lipmotion.mapping.phones import frame_targets

RATE = 16000


def _voiced(seconds: float, seed: int) -> np.ndarray:
    """A pulse train through a resonance: speech-like power above 100 Hz, none in the rumble band."""
    rng = np.random.default_rng(seed)
    x = np.zeros(int(seconds * RATE))
    x[:: RATE // 120] = 1.0
    x = sosfilt(butter(2, [400, 1200], "bandpass", fs=RATE, output="sos"), x)
    return 0.3 * x / np.max(np.abs(x)) + 1e-4 * rng.standard_normal(x.size)


def test_in_noise_is_seeded_and_at_the_stated_snr():
    x = _voiced(2.0, 0)
    a, b = accuracy.in_noise(x, RATE, 1000), accuracy.in_noise(x, RATE, 1000)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, accuracy.in_noise(x, RATE, 1002))
    noise = a - x
    snr = 10 * np.log10(np.mean(x[np.abs(x) > 0.1 * np.max(np.abs(x))] ** 2) / np.mean(noise**2))
    assert 15.0 - 0.5 <= snr <= 25.0 + 0.5


def test_in_noise_adds_rumble_on_odd_seeds_only():
    x = _voiced(2.0, 1)
    low = butter(4, 60, "low", fs=RATE, output="sos")

    def rumble_db(y):
        return 10 * np.log10(np.mean(sosfilt(low, y - x) ** 2) / np.mean(x**2))

    even, odd = accuracy.in_noise(x, RATE, 1000), accuracy.in_noise(x, RATE, 1001)
    assert rumble_db(odd) > rumble_db(even) + 15.0
    assert np.max(np.abs(odd)) <= 1.0


def test_in_channel_is_seeded_band_limited_and_keeps_the_timing():
    """dev-ru-channel: a seeded channel that colours the spectrum but moves no boundary (> 2 ms)."""
    rng = np.random.default_rng(5)
    x = 0.1 * rng.standard_normal(RATE)
    x[: RATE // 2] *= 0.01  # a quiet half, then a loud one: an onset at 0.5 s
    a = accuracy.in_channel(x, RATE, 3000)
    np.testing.assert_array_equal(a, accuracy.in_channel(x, RATE, 3000))
    assert not np.allclose(a, accuracy.in_channel(x, RATE, 3001))
    assert np.isclose(np.max(np.abs(a)), np.max(np.abs(x)))

    def band_db(y, lo, hi):
        return 10 * np.log10(np.mean(sosfilt(butter(4, [lo, hi], "bandpass", fs=RATE, output="sos"), y) ** 2))

    gain = {band: band_db(a, *band) - band_db(x, *band) for band in ((40, 90), (800, 1200), (6000, 7000))}
    assert gain[(40, 90)] < gain[(800, 1200)] - 10 and gain[(6000, 7000)] < gain[(800, 1200)] - 10
    # the timing holds: the onset of the loud half is where it was (within 2 ms)
    env = np.convolve(a**2, np.ones(32) / 32, "same")
    onset = np.flatnonzero(env > 0.5 * np.median(env[RATE // 2:]))[0] / RATE
    assert abs(onset - 0.5) < 0.002


def test_score_counts_a_closure_only_where_the_lips_meet():
    phones = [(0.0, 0.3, "sil"), (0.3, 0.5, "AA"), (0.5, 0.6, "M"), (0.6, 0.8, "AA"),
              (0.8, 1.1, "sil")]
    times = np.arange(111) / 100
    tg = frame_targets(phones, times, labels="arpabet")
    open_ = np.where((times > 0.3) & (times < 0.8), 1.0, 0.0)
    shut = open_.copy()
    shut[(times > 0.52) & (times < 0.58)] = 0.0
    assert accuracy.score(open_, None, tg)["closures"] == 0.0
    s = accuracy.score(shut, None, tg)
    assert s["closures"] == 1.0 and s["pauses"] == 1.0 and s["vowels"] == 1.0
    assert s["r_open"] > 0.8


def test_r_shape_scores_spreading_that_r_round_counts_against_a_tool():
    """A mouth that spreads on i and rounds on u: r_round calls the spreading wrong, r_shape right."""
    phones = [(0.0, 0.3, "sil"), (0.3, 0.6, "IY"), (0.6, 0.8, "sil"), (0.8, 1.1, "UW"),
              (1.1, 1.4, "sil")]
    times = np.arange(141) / 100
    tg = frame_targets(phones, times, labels="arpabet")
    open_ = np.where(~tg.pause, 1.0, 0.0)
    rounded = np.where((times >= 0.8) & (times < 1.1), 1.0, 0.0)
    spreading = rounded - np.where((times >= 0.3) & (times < 0.6), 0.3, 0.0)  # i: wider than at rest
    neutral_i = accuracy.score(open_, rounded, tg, rounded)
    spread_i = accuracy.score(open_, spreading, tg, spreading)
    assert neutral_i["r_round"] > spread_i["r_round"]
    assert spread_i["r_shape"] > neutral_i["r_shape"] > 0.8
    # the weight decides how much spreading the target asks for; 0 makes r_shape r_round
    flat = accuracy.score(open_, spreading, tg, spreading, spread_weight=0.0)
    assert flat["r_shape"] == pytest.approx(spread_i["r_round"])
    assert np.isnan(accuracy.score(open_, None, tg)["r_shape"])


def test_a_peers_lip_shape_is_its_rounding_less_its_spreading(tmp_path, monkeypatch):
    """run_peer reads the peer's time, openness, rounding, spread columns; shape = r - w * spread."""
    wav = tmp_path / "u.wav"
    wav.write_bytes(b"")
    venv = tmp_path / "peers" / "pylipsync" / "bin"
    venv.mkdir(parents=True)
    fake = venv / "python"  # stands in for the peer's venv: writes the CSV its script would
    fake.write_text('#!/bin/sh\nmkdir -p "$2"\n'
                    'printf "time,openness,rounding,spread\\n0,0.5,0.25,1\\n0.01,0.2,1,0\\n" > "$2/u.csv"\n'
                    'echo \'{"file": "\'"$3"\'", "seconds": 0.5}\'\n')
    fake.chmod(0o755)
    monkeypatch.setattr(accuracy, "PEERS_DIR", tmp_path / "peers")
    out, secs = accuracy.run_peer("pylipsync", [{"name": "u", "wav": wav}], tmp_path / "work",
                                  spread_weight=0.5)
    t, o, r, shape = out["u"]
    np.testing.assert_allclose(o, [0.5, 0.2])
    np.testing.assert_allclose(r, [0.25, 1.0])
    np.testing.assert_allclose(shape, [0.25 - 0.5, 1.0])
    assert secs["u"] == 0.5


def test_real_phones_tell_the_schwa_from_the_source_labels(tmp_path):
    """ARPAbet-39 merges the schwa into AH; the source labels beside it keep it apart."""
    arpa = tmp_path / "u.arpa.phones"
    arpa.write_text("0.00 0.10 sil\n0.10 0.20 DH\n0.20 0.30 AH\n0.30 0.45 K\n0.45 0.60 AH\n")
    src = tmp_path / "u.phones"
    src.write_text("0.00 0.10 pau\n0.10 0.20 dh\n0.20 0.30 ax\n0.30 0.45 k\n0.45 0.60 ah\n")
    assert [lab for _, _, lab in accuracy.real_phones(arpa)] == ["sil", "DH", "AX", "K", "AH"]
    for schwa in ("@", "\u0259", "AH0"):
        src.write_text(f"0.00 0.10 sil\n0.10 0.20 DH\n0.20 0.30 {schwa}\n0.30 0.45 K\n0.45 0.60 AH1\n")
        assert [lab for _, _, lab in accuracy.real_phones(arpa)][2:] == ["AX", "K", "AH"]
    src.write_text("0.00 0.10 sil\n0.10 0.25 dh\n")  # not the same phones: refused, not guessed
    with pytest.raises(RuntimeError, match="same phone times"):
        accuracy.real_phones(arpa)
    src.unlink()  # no source labels: the ARPAbet-39 phones as they are
    assert [lab for _, _, lab in accuracy.real_phones(arpa)][2] == "AH"


def test_bootstrap_interval_holds_the_mean_and_narrows_with_more_files():
    rng = np.random.default_rng(3)
    few = rng.normal(0.8, 0.1, 9)
    many = rng.normal(0.8, 0.1, 90)
    lo, hi = accuracy.bootstrap_interval(few)
    assert lo < np.mean(few) < hi
    assert accuracy.bootstrap_interval(few) == (lo, hi)  # seeded: a rerun prints the same
    lo90, hi90 = accuracy.bootstrap_interval(many)
    assert hi90 - lo90 < 0.6 * (hi - lo)
    # a file without the measure (NaN) is left out, not counted as 0
    assert accuracy.bootstrap_interval(np.append(few, np.nan)) == (lo, hi)
    assert np.isnan(accuracy.bootstrap_interval([np.nan, np.nan])[0])


def test_lead_is_paired_by_file():
    """Files differ far more than the tools do; pairing by file sees the small steady lead."""
    files = np.linspace(0.3, 0.9, 12)
    ours, theirs = files + 0.02, files
    lo, hi = accuracy.bootstrap_interval(accuracy.lead(ours, theirs))
    assert lo == pytest.approx(0.02) and hi == pytest.approx(0.02)
    lo_unpaired = accuracy.bootstrap_interval(ours)[0] - accuracy.bootstrap_interval(theirs)[1]
    assert lo_unpaired < 0 < lo
    assert np.isnan(accuracy.lead([0.5, np.nan], [0.4, 0.4])[1])


def test_calibrated_rows_use_each_voices_own_profile(tmp_path):
    """--calibrated: one profile per held-out voice, from its held vowels, applied to its files."""
    profiles = accuracy.calibrated_profiles(tmp_path)
    assert sorted(profiles) == sorted(accuracy.espeak_corpus.TEST_VARIANTS)
    for name, p in profiles.items():
        assert p.name == name and p.cepstrum_scale is not None and p.speech_db is not None
    assert len({float(p.cepstrum_scale[0]) for p in profiles.values()}) == len(profiles)
    s, rate, phones = accuracy.espeak_corpus.synthesize_fresh("Bob bought a pie.", voice="en-us+f4")
    wav = tmp_path / "f4.wav"
    accuracy.espeak_corpus.write_wav(wav, s, rate)
    items = [{"set": "synthetic", "name": "f4", "wav": wav, "phones": phones, "labels": "espeak",
              "voice": "en-us+f4"}]
    face = accuracy.load_face()
    got, _ = accuracy.run_lipmotion_calibrated(items, "offline", face, profiles)
    assert list(got) == ["f4"]
    want, _ = accuracy.run_lipmotion(items, "offline", face, profile=profiles["f4"])
    plain, _ = accuracy.run_lipmotion(items, "offline", face)
    assert np.array_equal(got["f4"][1], want["f4"][1])
    assert not np.array_equal(got["f4"][2], plain["f4"][2])  # the profile changes the rounding


def test_dev_en_is_natural_english_written_as_plain_named_wavs(tmp_path):
    import asterisk_corpus

    if not asterisk_corpus.available():
        pytest.skip("needs apt-get install asterisk-core-sounds-en-g722 asterisk-core-sounds-en "
                    "and pip install pocketsphinx (.ci/run installs them)")
    items = accuracy.dev_en_items(tmp_path, limit=3)
    assert len(items) == 3
    for it in items:
        assert it["set"] == "dev-en" and it["labels"] == "arpabet"
        # one flat folder of files the peers can name their outputs after
        assert it["wav"].parent == tmp_path and it["wav"].is_file()
        assert "/" not in it["name"] and ":" not in it["name"]
        assert len({lab for _, _, lab in it["phones"]}) >= 2
        times = np.arange(0, it["phones"][-1][1], 0.01)
        assert frame_targets(it["phones"], times, labels="arpabet").openness.max() > 0.5
    assert accuracy.DEV_SETS[:4] == accuracy.DEV_SETS_D4 and "dev-en" in accuracy.DEV_SETS


def test_rhubarb_cues_are_read_back_through_the_shape_table(tmp_path):
    """A Rhubarb TSV holds each cue from its start to the next one's; the last X to the end."""
    tsv = tmp_path / "cues.tsv"
    tsv.write_text("0.00\tX\n0.10\tA\n0.25\tD\n0.40\tF\n0.52\tX\n")
    times, openness, rounding, shape = accuracy.read_cues(tsv, 0.6)
    assert times.size == 61 and times[-1] == pytest.approx(0.6)
    at = {t: k for k, t in enumerate(np.round(times, 2))}
    assert openness[at[0.05]] == 0.0 and openness[at[0.1]] == 0.0  # X, then A: closed
    assert openness[at[0.3]] == accuracy.CUE_SHAPES["D"][0] == 1.0
    assert rounding[at[0.45]] == accuracy.CUE_SHAPES["F"][1] and rounding[at[0.3]] == 0.0
    assert openness[at[0.55]] == 0.0 and shape[at[0.45]] == pytest.approx(1.0)


def test_long_sets_join_lines_with_their_phones_and_words(tmp_path):
    rate = 16000
    items = []
    for k, (secs, text) in enumerate([(1.0, "one two"), (1.5, "three"), (0.5, "four five six")]):
        wav = tmp_path / f"line{k}.wav"
        sf.write(wav, np.zeros(int(secs * rate), np.float32), rate, subtype="PCM_16")
        items.append({"set": "x", "name": f"line{k}", "wav": wav, "labels": "arpabet",
                      "language": "en-us", "text": text,
                      "phones": [(0.0, 0.2, "sil"), (0.2, secs, "AA")]})
    out = accuracy.joined_items(items, tmp_path / "long", "dev-so-long", seconds=2.0)
    assert [it["text"] for it in out] == ["one two three four five six"]  # a short tail is joined
    phones = out[0]["phones"]
    assert all(b >= a for a, b, _ in phones) and phones[0][0] == 0.0
    aa = [s for s, e, lab in phones if lab == "AA"]
    assert len(aa) == 3 and aa[1] - aa[0] > 1.0 + 0.3 and aa[2] - aa[1] > 1.5 + 0.3
    info = sf.info(out[0]["wav"])
    assert info.samplerate == rate and info.duration > 3.0 + 2 * 0.3


def test_closures_report_splits_the_closures_as_score_counts_them(tmp_path, capsys):
    """benchmarks/closures.py: one row per p/b/m that accuracy.score counts, closed as it says."""
    import closures

    phones = [(0.0, 0.3, "sil"), (0.3, 0.5, "AA"), (0.5, 0.6, "M"), (0.6, 0.8, "AA"),
              (0.8, 0.84, "P"), (0.84, 1.0, "AA"), (1.0, 1.3, "sil")]
    wav = tmp_path / "x.wav"
    sf.write(wav, np.zeros(int(1.3 * RATE)), RATE)
    item = {"name": "x", "wav": wav, "phones": phones, "labels": "arpabet", "set": "t"}
    times = np.arange(131) / 100
    openness = np.where((times > 0.3) & (times < 1.0), 1.0, 0.0)
    openness[(times > 0.52) & (times < 0.58)] = 0.0  # the M closes, the short P does not
    rows = closures.closure_rows([item], {"x": (times, openness, None, None)})
    assert [(r["label"], r["closed"]) for r in rows] == [("M", True), ("P", False)]
    assert rows[1]["after vowel"] and rows[1]["before vowel"] and rows[1]["lowest"] == 1.0
    tg = frame_targets(phones, times, labels="arpabet")
    assert accuracy.score(openness, None, tg)["closures"] == 0.5
    closures.report(rows)
    assert "2 p/b/m scored, 0.500 closed" in capsys.readouterr().out


def test_closures_report_counts_the_lips_shut_away_from_the_pbm(tmp_path, capsys):
    """benchmarks/closures.py: a shut run inside a vowel counts; one that meets a p/b/m does not."""
    import closures

    phones = [(0.0, 0.3, "sil"), (0.3, 0.5, "AA"), (0.5, 0.6, "M"), (0.6, 0.9, "IY"),
              (0.9, 1.0, "F"), (1.0, 1.3, "sil")]
    wav = tmp_path / "x.wav"
    sf.write(wav, np.zeros(int(1.3 * RATE)), RATE)
    item = {"name": "x", "wav": wav, "phones": phones, "labels": "arpabet", "set": "t"}
    times = np.arange(131) / 100
    openness = np.where((times > 0.32) & (times < 1.0), 1.0, 0.0)  # opens from rest at 0.33 s
    openness[(times > 0.47) & (times < 0.58)] = 0.0  # shut from the vowel into the M: the M's
    openness[(times > 0.72) & (times < 0.78)] = 0.0  # shut in the middle of the IY: elsewhere
    openness[(times > 0.93) & (times < 0.96)] = 0.0  # and in the F
    runs, shut, frames = closures.elsewhere_runs([item], {"x": (times, openness, None, None)})
    assert [(r["label"], r["kind"], r["frames"]) for r in runs] == [("IY", "vowel", 5),
                                                                     ("F", "f/v", 2)]
    # speech 0.30-0.99 s less the M's 0.47-0.63 s and the opening from rest (0.30-0.32 s)
    assert shut == 7 and frames == 70 - 17 - 3
    closures.report_elsewhere(runs, shut, frames)
    assert "2 runs (vowel 1, f/v 1, consonant 0; most in IY 1, F 1), 0.140 of those frames" \
        in capsys.readouterr().out
