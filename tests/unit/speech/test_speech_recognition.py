"""The real recogniser on synthesised speech: decoding, streaming with endpointing, rejection."""

from __future__ import annotations

import numpy as np
import pytest

from services.speech.audio import RATE, speech_bounds
from services.speech.config import EndpointingSettings, SpeechSettings
from services.speech.decoder import DecoderError, GrammarDecoder
from services.speech.language import Language, Meaning, default_language
from services.speech.noise import mix, pad, seeded, white
from services.speech.pipeline import Pipeline
from services.speech.tts import Synthesiser, Voice

VOICE = Voice("en-us", 160, 50)


@pytest.fixture(scope="module")
def synth() -> Synthesiser:
    return Synthesiser()  # the shared cache (~/.cache/brian): each sentence is synthesised once


@pytest.fixture(scope="module")
def pipeline() -> Pipeline:
    return Pipeline(SpeechSettings())


def said(synth: Synthesiser, text: str, snr_db: float = 40.0, voice: Voice = VOICE) -> tuple[np.ndarray, float]:
    """``text`` in noise with 0.4 s before and 0.8 s after; and where its speech truly ends."""
    speech = synth.speak(text, voice)
    x = pad(speech, 0.4, 0.8)
    return mix(x, white(len(x), seeded(text, snr_db)), snr_db), 0.4 + speech_bounds(speech)[1] / RATE


@pytest.mark.parametrize(("text", "meaning"), [
    ("What was under B 2?", Meaning("recall", (("cell", "B2"),))),
    ("Can you show me the other apple?", Meaning("localise", (("card", "apple"),))),
    ("What card is this?", Meaning("identify")),
    ("Can we take a short break?", Meaning("break")),
    ("Yes, that's right.", Meaning("yes")),
])
def test_game_sentences_are_recognised_with_their_slots(synth, pipeline, text: str, meaning: Meaning) -> None:
    audio, _ = said(synth, text)
    [rec] = pipeline.recognise(audio)
    assert not rec.scoring.rejected
    best = rec.scoring.hypotheses[0]
    assert best.meaning == meaning
    assert best.confidence > 0.6
    assert len(best.word_confidences) == len(best.words) and all(0 <= c <= 1 for c in best.word_confidences)
    msg = rec.hypotheses()[0]
    assert msg.intent == meaning.intent and msg.slots == dict(meaning.slots)


def test_a_stream_of_utterances_gives_one_segment_each_soon_after_each_ends(synth, pipeline) -> None:
    texts = ["Where is the other cat?", "No, that's not it.", "I need a little break."]
    parts, ends, t = [], [], 0.0
    for text in texts:
        speech = synth.speak(text, VOICE)
        gap = np.zeros(int(1.2 * RATE), np.float32)
        parts += [gap, speech]
        ends.append(t + 1.2 + speech_bounds(speech)[1] / RATE)
        t += 1.2 + len(speech) / RATE
    parts.append(np.zeros(RATE, np.float32))
    stream = np.concatenate(parts)
    stream = mix(stream, white(len(stream), seeded("stream")), 30)
    sr = pipeline.stream()
    segments = []
    for i in range(0, len(stream), 480):
        segments += sr.feed(stream[i:i + 480])
    segments += sr.end()
    assert [pipeline.score(s).scoring.hypotheses[0].meaning.intent for s in segments] == ["localise", "no", "break"]
    for seg, end in zip(segments, ends):
        assert 0.0 < seg.endpoint_s - end < 0.45
        assert seg.start_s < seg.end_s <= seg.endpoint_s


def test_a_final_sentence_ends_early_and_one_a_longer_one_extends_waits(synth, pipeline) -> None:
    audio, _ = said(synth, "Where is the other cat?")
    assert pipeline.recognise(audio)[0].segment.rule == "early"
    audio, _ = said(synth, "Yes.")  # "yes please" could follow
    assert pipeline.recognise(audio)[0].segment.rule == "window"


@pytest.mark.parametrize("text", ["What time is it?", "My hands are cold today."])
def test_out_of_grammar_speech_is_rejected_or_gets_a_low_confidence(synth, pipeline, text: str) -> None:
    audio, _ = said(synth, text)
    recs = pipeline.recognise(audio)
    assert recs, "the sentence was not even found as speech"
    for rec in recs:
        assert rec.scoring.rejected or rec.scoring.hypotheses[0].confidence < 0.5


def test_noise_and_digital_silence_alone_give_no_segment(pipeline) -> None:
    assert pipeline.recognise(np.zeros(2 * RATE, np.float32)) == []
    assert pipeline.recognise(0.01 * white(2 * RATE, seeded("floor"))) == []


def test_speech_longer_than_the_limit_is_cut_and_rejected(synth) -> None:
    settings = SpeechSettings(endpointing=EndpointingSettings(max_speech_s=0.6))
    audio, _ = said(synth, "Do you remember what card was under C 3?")
    recs = Pipeline(settings).recognise(audio)
    assert recs and recs[0].segment.truncated
    assert recs[0].scoring.rejected and "longer than" in recs[0].scoring.reason
    assert recs[0].segment.raw.nbest == ()  # no N-best search for what is rejected anyway


def test_int16_input_decodes_like_float(synth, pipeline) -> None:
    audio, _ = said(synth, "Help me, please.")
    as_int = (audio * 32767).astype(np.int16)
    a = pipeline.recognise(audio)[0].scoring.hypotheses[0]
    b = pipeline.recognise(as_int)[0].scoring.hypotheses[0]
    assert a.meaning == b.meaning == Meaning("help")


def test_another_deck_changes_what_can_be_heard(synth) -> None:
    p = Pipeline(SpeechSettings())
    audio, _ = said(synth, "Where is the other boat?")
    assert p.set_deck(["boat", "apple", "bell", "cat", "duck", "fish", "house", "moon"])
    assert not p.set_deck(["boat", "apple", "bell", "cat", "duck", "fish", "house", "moon"])
    best = p.recognise(audio)[0].scoring.hypotheses[0]
    assert best.meaning == Meaning("localise", (("card", "boat"),))


def test_a_card_name_without_pronunciation_is_refused_unless_given_one() -> None:
    lang = Language.load(deck=["zorbleflux"])
    with pytest.raises(DecoderError, match="zorbleflux"):
        GrammarDecoder(lang)
    GrammarDecoder(lang, pronunciations={"zorbleflux": "Z AO R B AH L F L AH K S"})


def test_a_fresh_channel_makes_a_result_independent_of_what_came_before(synth, pipeline) -> None:
    audio, _ = said(synth, "What was under C 3?", snr_db=10)
    other, _ = said(synth, "I need a little break.", snr_db=25)
    first = pipeline.recognise(audio)[0].scoring.features
    pipeline.recognise(other)
    assert pipeline.recognise(audio)[0].scoring.features == first
    # continuing the channel keeps what the decoder learnt of it (its cepstral mean)
    pipeline.recognise(other)
    assert pipeline.recognise(audio, fresh_channel=False)[0].scoring.features != first


class _FakeHyp:
    def __init__(self, hypstr: str, score: float) -> None:
        self.hypstr, self.score, self.prob = hypstr, score, 1.0


class _FakeSeg:
    def __init__(self, word: str, start: int) -> None:
        self.word, self.prob, self.start_frame, self.end_frame, self.ascore = word, 0.9, start, start + 19, 0.5


class _FakePs:
    """What pocketsphinx returns after an utterance: the Viterbi path and the lattice's N-best."""

    def __init__(self, viterbi: str, score: float, nbest: list[tuple[str, float]]) -> None:
        self._hyp, self._nbest = _FakeHyp(viterbi, score), [_FakeHyp(w, s) for w, s in nbest]

    def n_frames(self) -> int:
        return 100

    def hyp(self) -> _FakeHyp:
        return self._hyp

    def seg(self) -> list[_FakeSeg]:
        return [_FakeSeg(w, 20 * i) for i, w in enumerate(self._hyp.hypstr.split())]

    def nbest(self) -> list[_FakeHyp]:
        return self._nbest


def _decoder_with(ps: _FakePs) -> GrammarDecoder:
    d = object.__new__(GrammarDecoder)
    d.language, d.nbest_paths, d.nbest_distinct, d._ps = default_language(), 200, 10, ps
    return d


def test_the_viterbi_sentence_missing_from_the_lattice_nbest_is_added_with_its_own_score() -> None:
    import math

    from services.speech.confidence import Calibration, score

    # with bestpath off the words are the forward Viterbi path; the lattice's A* N-best can lack it
    ps = _FakePs("where is the other bell", 0.60, [("where is the other", 0.62), ("where is the other fish", 0.605)])
    r = _decoder_with(ps)._result()
    assert r.words == ("where", "is", "the", "other", "bell")
    by_words = {c.words: c.log_score for c in r.nbest}
    assert by_words[r.words] == pytest.approx(math.log(0.60))
    assert [c.log_score for c in r.nbest] == sorted((c.log_score for c in r.nbest), reverse=True)
    s = score(r, default_language(), Calibration(temperature=0.02), use="nbest", reject_below=0.0)
    bell = next(h for h in s.hypotheses if h.meaning == r.meaning)
    assert bell.confidences["nbest"] > 0.0
    confs = [h.confidence for h in s.hypotheses]
    assert confs == sorted(confs, reverse=True)


def test_a_viterbi_sentence_the_nbest_has_keeps_the_lattice_score() -> None:
    import math

    ps = _FakePs("yes", 0.70, [("yes", 0.72), ("yeah", 0.71)])
    r = _decoder_with(ps)._result()
    assert [(c.words, round(c.log_score, 6)) for c in r.nbest] == [(("yes",), round(math.log(0.72), 6)),
                                                                    (("yeah",), round(math.log(0.71), 6))]


@pytest.mark.parametrize(("decoder", "says"), [
    ({"bema": 1e-60}, "speech.decoder: pocketsphinx has no option 'bema'"),
    ({"bogus_option": 1}, "speech.decoder: pocketsphinx has no option 'bogus_option'"),
    ({"beam": "abc"}, "speech.decoder: pocketsphinx refused"),
])
def test_a_bad_decoder_option_is_a_config_error_naming_the_setting(decoder: dict, says: str) -> None:
    from common.config import ConfigError

    with pytest.raises(ConfigError, match=says):
        Pipeline(SpeechSettings(decoder=decoder))


def test_a_configured_calibration_file_must_exist_and_be_a_model(tmp_path) -> None:
    from common.config import ConfigError

    with pytest.raises(ConfigError, match=r"speech.calibration: .*typo.json does not exist"):
        Pipeline(SpeechSettings(calibration=tmp_path / "typo.json"))
    (tmp_path / "empty.json").write_text("{}")
    with pytest.raises(ConfigError, match=r"speech.calibration: .*empty.json: no features"):
        Pipeline(SpeechSettings(calibration=tmp_path / "empty.json"))


def test_a_bad_decoder_option_through_the_environment_fails_the_service_configure(monkeypatch) -> None:
    from common.config import ConfigError
    from services.speech.config import SpeechConfig

    monkeypatch.setenv("BRIAN_SPEECH__RECOGNIZER", "pocketsphinx")
    monkeypatch.setenv("BRIAN_SPEECH__DECODER__BEMA", "1e-60")
    settings = SpeechConfig().speech
    assert "bema" in settings.decoder
    with pytest.raises(ConfigError, match="speech.decoder: pocketsphinx has no option 'bema'"):
        Pipeline(settings)
