"""PocketSphinx constrained to the game's grammar: one speech segment in, the raw result out.

The decoder searches the JSGF grammar generated from the language file with the en-us acoustic
model and dictionary that ship in the pocketsphinx wheel (nothing is downloaded). It returns the
best path with per-word lattice posteriors and acoustic scores, and the N-best sentences with
their path scores; turning those into confidences is :mod:`services.speech.confidence`'s job.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

import numpy as np

from services.speech.language import Language, Meaning

FRAME_RATE = 100
"""Decoder frames per second (10 ms hop)."""


class DecoderError(RuntimeError):
    """The decoder cannot be built (a word missing from the dictionary, a bad grammar)."""


class DecoderOptionError(DecoderError):
    """A pocketsphinx option (``speech.decoder``) that does not exist or has a bad value."""


@dataclass(frozen=True)
class WordSeg:
    """One word of the best path.

    Parameters:
        word: The word (pronunciation variant marks such as ``(2)`` removed).
        posterior: Its lattice posterior, 0-1 (pocketsphinx ``Segment.prob``).
        start_s: Start within the segment, seconds.
        end_s: End within the segment, seconds.
        log_acoustic: Natural-log acoustic score, normalised per frame by the best senone.
    """

    word: str
    posterior: float
    start_s: float
    end_s: float
    log_acoustic: float


@dataclass(frozen=True)
class Candidate:
    """A distinct sentence of the N-best list.

    Parameters:
        words: The words (fillers removed).
        meaning: Its meaning, or ``None`` if it is not a complete grammar sentence.
        log_score: Natural-log path score (higher is better; differences are likelihood ratios).
    """

    words: tuple[str, ...]
    meaning: Meaning | None
    log_score: float


@dataclass(frozen=True)
class RawResult:
    """What the decoder found in one speech segment.

    Parameters:
        words: The best path's words (``()`` when nothing was found).
        meaning: The best path's meaning; ``None`` if the path is not a complete sentence.
        segments: The best path's words with posteriors, times and acoustic scores.
        nbest: Distinct N-best sentences, best first.
        n_frames: Frames decoded.
    """

    words: tuple[str, ...]
    meaning: Meaning | None
    segments: tuple[WordSeg, ...] = ()
    nbest: tuple[Candidate, ...] = field(default_factory=tuple)
    n_frames: int = 0


def _is_filler(word: str) -> bool:
    return word.startswith(("<", "[", "+", "("))


def _base(word: str) -> str:
    return word.split("(", 1)[0]


def _log_score(score: float) -> float:
    """Natural log of a pocketsphinx path score (``Hypothesis.score``, linear in the binding)."""
    return math.log(max(float(score), 1e-300))


class GrammarDecoder:
    """A pocketsphinx decoder searching the language's JSGF grammar.

    Not thread-safe: one thread decodes at a time.
    """

    def __init__(self, language: Language, nbest_paths: int = 200, nbest_distinct: int = 10,
                 pronunciations: dict[str, str] | None = None, **ps_config: object) -> None:
        """Build the decoder (about 0.2 s: the acoustic model and dictionary load).

        Args:
            language: The game's language (grammar and intent mapping).
            nbest_paths: Most N-best paths read (many differ only in silences or variants).
            nbest_distinct: Stop reading once this many distinct sentences are found.
            pronunciations: Extra words as ``{"word": "W ER D"}`` (CMU phones), for card names
                the shipped dictionary lacks.
            **ps_config: Further pocketsphinx options (``beam=1e-60``).

        Raises:
            DecoderError: If a grammar word has no pronunciation, or pocketsphinx refuses
                the grammar.
        """
        from pocketsphinx import Decoder

        self.language = language
        self.nbest_paths = nbest_paths
        self.nbest_distinct = nbest_distinct
        # a fixed dither seed: the same audio decodes the same in every process
        config = {"lm": None, "dither": True, "seed": 1, "loglevel": "FATAL", **ps_config}
        try:
            self._ps = Decoder(**config)
        except KeyError as exc:
            # pocketsphinx says "Unknown key b'bema'"
            said = str(exc.args[0] if exc.args else exc)
            m = re.search(r"b?'([^']*)'", said)
            raise DecoderOptionError(f"speech.decoder: pocketsphinx has no option {m.group(1) if m else said!r} "
                                     f"(given: {sorted(ps_config)})") from None
        except (ValueError, TypeError, RuntimeError) as exc:
            raise DecoderOptionError(f"speech.decoder: pocketsphinx refused the options "
                                     f"{ {k: ps_config[k] for k in sorted(ps_config)} } ({exc})") from None
        for word, phones in (pronunciations or {}).items():
            try:
                self._ps.add_word(word, phones, False)
            except RuntimeError as exc:  # pocketsphinx says only "Failed to add word <w>"
                raise DecoderError(f"speech.pronunciations: {word!r}: {phones!r} is not a pronunciation "
                                   f"pocketsphinx accepts (CMU phones separated by spaces, e.g. 'Z IY B R AH'): "
                                   f"{exc}") from None
        missing = sorted(w for w in language.vocabulary() if self._ps.lookup_word(w) is None)
        if missing:
            raise DecoderError(f"no pronunciation for {missing}: add them to speech.pronunciations "
                               f"(CMU phones, e.g. {{'{missing[0]}': 'W ER D'}})")
        try:
            self._ps.add_jsgf_string("game", language.jsgf())
        except (RuntimeError, ValueError) as exc:
            raise DecoderError(f"pocketsphinx refused the grammar: {exc}") from None
        self._ps.activate_search("game")
        self._in_utt = False
        self._cmn0 = self._ps.get_cmn()

    def reset_channel(self) -> None:
        """Forget the cepstral mean learnt so far (a new audio stream is a new channel).

        pocketsphinx carries its CMN estimate, noise estimate and dither generator from one
        utterance to the next; within one microphone stream that adapts to the room, but across
        streams it would make a result depend on what was decoded before.
        """
        self._ps.reinit_feat()
        self._ps.set_cmn(self._cmn0)

    # -- streaming -------------------------------------------------------------------------------
    def start(self) -> None:
        """Begin an utterance."""
        if self._in_utt:
            self._ps.end_utt()
        self._ps.start_utt()
        self._in_utt = True

    def feed(self, pcm: bytes) -> None:
        """Decode more 16 kHz 16-bit mono PCM of the current utterance."""
        self._ps.process_raw(pcm, False, False)

    def partial(self) -> tuple[str, ...]:
        """The best path so far in the current utterance (fillers removed)."""
        hyp = self._ps.hyp()
        if hyp is None or not hyp.hypstr:
            return ()
        return tuple(_base(w) for w in hyp.hypstr.split() if not _is_filler(w))

    def finish(self, nbest: bool = True) -> RawResult:
        """End the utterance and read its result (without the N-best search, for a segment that
        will be rejected anyway: on long babble it took up to 1.7 s)."""
        self._ps.end_utt()
        self._in_utt = False
        return self._result(nbest)

    def decode(self, samples: np.ndarray) -> RawResult:
        """Decode one whole segment of float samples (16 kHz mono)."""
        from services.speech.audio import to_int16

        self._ps.start_utt()
        self._ps.process_raw(to_int16(samples).tobytes(), False, True)
        self._ps.end_utt()
        return self._result()

    # -- results ---------------------------------------------------------------------------------
    def _result(self, nbest: bool = True) -> RawResult:
        n_frames = self._ps.n_frames()
        hyp = self._ps.hyp()
        if hyp is None:
            return RawResult((), None, n_frames=n_frames)
        segs = tuple(
            WordSeg(_base(s.word), float(s.prob), s.start_frame / FRAME_RATE, (s.end_frame + 1) / FRAME_RATE,
                    math.log(max(s.ascore, 1e-300)))
            for s in self._ps.seg() if not _is_filler(s.word)
        )
        words = tuple(s.word for s in segs)
        return RawResult(words, self.language.parse(words) if words else None, segs,
                         self._nbest(words, _log_score(hyp.score)) if nbest else (), n_frames)

    def _nbest(self, viterbi: tuple[str, ...] = (), viterbi_score: float = -math.inf) -> tuple[Candidate, ...]:
        """The lattice's distinct N-best sentences, plus the Viterbi sentence if they lack it.

        With ``bestpath`` off the result's words are the forward Viterbi path, but the N-best list
        is an A* search of the word lattice, which ranks paths its own way: the Viterbi sentence
        may be missing from the first ``nbest_paths`` (white noise at 10 dB: a quarter of
        segments). Then it is added with its own path score, so its meaning has its share of the
        N-best mass instead of none.
        """
        best: dict[tuple[str, ...], float] = {}
        for i, entry in enumerate(self._ps.nbest() or ()):
            if i >= self.nbest_paths or len(best) >= self.nbest_distinct:
                break
            if entry is None or not entry.hypstr:
                continue
            words = tuple(_base(w) for w in entry.hypstr.split() if not _is_filler(w))
            if not words:
                continue
            score = _log_score(entry.score)
            if score > best.get(words, -math.inf):
                best[words] = score
        if viterbi and viterbi not in best and viterbi_score > -math.inf:
            best[viterbi] = viterbi_score
        ranked = sorted(best.items(), key=lambda kv: -kv[1])
        return tuple(Candidate(w, self.language.parse(w), s) for w, s in ranked)
