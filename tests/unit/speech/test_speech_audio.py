"""Audio intake (services/speech/audio.py): WAV formats, resampling, and clear errors for bad audio."""

from __future__ import annotations

import io
import re
import struct
import wave

import numpy as np
import pytest

from services.speech.audio import RATE, AudioError, Resampler, from_samples, read_wav, resample, speech_bounds


def wav_bytes(x: np.ndarray, rate: int, width: int = 2) -> bytes:
    """Float samples ``(n,)`` or ``(n, channels)`` as a PCM WAV file of ``width`` bytes per sample."""
    x = np.atleast_2d(x.T).T
    buf = io.BytesIO()
    with wave.open(buf, "wb") as w:
        w.setnchannels(x.shape[1])
        w.setsampwidth(width)
        w.setframerate(rate)
        if width == 1:
            data = (np.clip(x, -1, 1) * 127 + 128).astype(np.uint8).tobytes()
        elif width == 3:
            v = (np.clip(x, -1, 1) * (2**23 - 1)).astype(np.int32).reshape(-1)
            data = np.stack([v & 255, (v >> 8) & 255, (v >> 16) & 255], axis=1).astype(np.uint8).tobytes()
        else:
            dtype = np.int16 if width == 2 else np.int32
            data = (np.clip(x, -1, 1) * (2 ** (8 * width - 1) - 1)).astype(dtype).tobytes()
        w.writeframes(data)
    return buf.getvalue()


def tone(rate: int, seconds: float = 0.5, hz: float = 440.0, amp: float = 0.5) -> np.ndarray:
    t = np.arange(int(rate * seconds)) / rate
    return (amp * np.sin(2 * np.pi * hz * t)).astype(np.float32)


def dominant_hz(x: np.ndarray, rate: int = RATE) -> float:
    spectrum = np.abs(np.fft.rfft(x * np.hanning(len(x))))
    return float(np.fft.rfftfreq(len(x), 1 / rate)[np.argmax(spectrum)])


@pytest.mark.parametrize("width", [1, 2, 3, 4])
def test_pcm_wav_of_every_sample_width_reads_as_the_same_signal(width: int) -> None:
    a = read_wav(wav_bytes(tone(RATE), RATE, width))
    assert a.source_rate == RATE and a.warnings() == []
    assert np.allclose(a.samples, tone(RATE), atol=0.02)


@pytest.mark.parametrize("rate", [8000, 22050, 44100, 48000])
def test_other_rates_are_resampled_to_16_khz_keeping_the_pitch(rate: int) -> None:
    a = read_wav(wav_bytes(tone(rate, 1.0), rate))
    assert len(a.samples) == pytest.approx(RATE, abs=2)
    assert dominant_hz(a.samples) == pytest.approx(440, abs=2)
    assert a.warnings() == [f"resampled from {rate} Hz to 16000 Hz"]


def test_stereo_is_mixed_down_to_mono() -> None:
    x = np.stack([tone(RATE), tone(RATE)], axis=1)
    a = read_wav(wav_bytes(x, RATE))
    assert a.samples.ndim == 1 and a.source_channels == 2
    assert "mixed 2 channels down to mono" in a.warnings()


def test_clipped_audio_is_kept_with_a_warning() -> None:
    a = read_wav(wav_bytes(np.clip(tone(RATE, amp=3.0), -1, 1), RATE))
    assert a.clipped_fraction > 0.5
    assert any(w.startswith("clipped") for w in a.warnings())


@pytest.mark.parametrize(("data", "code"), [
    (b"hello, not audio at all", "not_audio"),
    (b"RIFF\x00\x00\x00\x00WAVEjunk", "not_audio"),
    (wav_bytes(np.zeros(0, np.float32), RATE), "empty"),
    (wav_bytes(np.zeros(RATE, np.float32), RATE), "silent"),
])
def test_unusable_files_get_a_clear_error(data: bytes, code: str) -> None:
    with pytest.raises(AudioError) as err:
        read_wav(data)
    assert err.value.code == code and str(err.value)


def pcm_bytes(x: np.ndarray, width: int) -> bytes:
    """Interleaved little-endian PCM of float samples ``(n, channels)``, written by hand."""
    v = np.round(np.clip(x, -1, 1) * (2 ** (8 * width - 1) - 1)).astype(np.int64).reshape(-1)
    return b"".join(int(s).to_bytes(width, "little", signed=True) for s in v)


def riff(*chunks: tuple[bytes, bytes]) -> bytes:
    body = b"WAVE" + b"".join(cid + struct.pack("<I", len(b)) + b + (b"\0" if len(b) & 1 else b"") for cid, b in chunks)
    return b"RIFF" + struct.pack("<I", len(body)) + body


def extensible_fmt(rate: int, channels: int, bits: int, subformat: int = 1, valid_bits: int | None = None) -> bytes:
    """A 40-byte WAVE_FORMAT_EXTENSIBLE fmt chunk (as sox and ffmpeg write for 24-bit or > 2 channels)."""
    width = bits // 8
    guid = struct.pack("<H", subformat) + bytes.fromhex("000000001000800000aa00389b71")
    return (struct.pack("<HHIIHH", 0xFFFE, channels, rate, rate * channels * width, channels * width, bits)
            + struct.pack("<HHI", 22, valid_bits or bits, (1 << channels) - 1) + guid)


@pytest.mark.parametrize("bits", [16, 24])
@pytest.mark.parametrize("channels", [1, 4])
def test_wave_format_extensible_pcm_reads_like_plain_pcm(bits: int, channels: int) -> None:
    x = np.repeat(tone(RATE)[:, None], channels, axis=1)
    data = riff((b"fmt ", extensible_fmt(RATE, channels, bits)), (b"LIST", b"INFOjunk1"), (b"data", pcm_bytes(x, bits // 8)))
    a = read_wav(data)
    assert a.source_channels == channels and a.source_rate == RATE
    assert np.allclose(a.samples, tone(RATE), atol=1e-3)
    assert a.warnings() == ([] if channels == 1 else [f"mixed {channels} channels down to mono"])


def test_extensible_with_fewer_valid_bits_than_its_container_and_another_rate() -> None:
    x = tone(48000)[:, None]
    a = read_wav(riff((b"fmt ", extensible_fmt(48000, 1, 24, valid_bits=20)), (b"data", pcm_bytes(x, 3))))
    assert a.source_rate == 48000 and dominant_hz(a.samples) == pytest.approx(440, abs=3)


@pytest.mark.parametrize(("fmt", "says"), [
    (extensible_fmt(RATE, 1, 32, subformat=3), "unknown subformat|IEEE float"),
    (struct.pack("<HHIIHH", 3, 1, RATE, RATE * 4, 4, 32), "IEEE float"),
    (struct.pack("<HHIIHH", 1, 1, 20_000_000, 40_000_000, 2, 16), "20000000 Hz"),
    (struct.pack("<HHIIHH", 1, 1, 1000, 2000, 2, 16), "1000 Hz"),
    (struct.pack("<HHIIHH", 1, 0, RATE, 0, 0, 16), "0 channels"),
    (struct.pack("<HHI", 1, 1, RATE), "fmt chunk of 8 bytes"),
])
def test_impossible_formats_are_not_audio_and_say_why(fmt: bytes, says: str) -> None:
    with pytest.raises(AudioError) as err:
        read_wav(riff((b"fmt ", fmt), (b"data", b"\0\1" * 1000)))
    assert err.value.code == "not_audio"
    assert re.search(says, str(err.value)), str(err.value)


def test_an_absurd_rate_is_refused_before_anything_is_allocated() -> None:
    # a 20 MHz header with a 10 s data chunk claimed: refused on the header, not resampled
    head = struct.pack("<HHIIHH", 1, 1, 20_000_000, 40_000_000, 2, 16)
    data = b"RIFF" + struct.pack("<I", 36 + 400_000_000) + b"WAVEfmt " + struct.pack("<I", 16) + head
    data += b"data" + struct.pack("<I", 400_000_000) + b"\1\0" * 50_000
    with pytest.raises(AudioError, match="20000000 Hz") as err:
        read_wav(data)
    assert err.value.code == "not_audio"


def test_a_zero_byte_file_is_empty_with_a_message(tmp_path) -> None:
    (tmp_path / "empty.wav").write_bytes(b"")
    for source in (tmp_path / "empty.wav", b""):
        with pytest.raises(AudioError) as err:
            read_wav(source)
        assert err.value.code == "empty" and "empty" in str(err.value) and "()" not in str(err.value)


def test_a_riff_header_without_a_fmt_chunk_names_what_is_missing() -> None:
    with pytest.raises(AudioError, match="no fmt chunk") as err:
        read_wav(riff((b"data", b"\0\0" * 100)))
    assert err.value.code == "not_audio"


def test_a_data_chunk_longer_than_the_file_is_read_as_far_as_it_goes() -> None:
    whole = wav_bytes(tone(RATE), RATE)
    cut = whole[: 44 + RATE // 2]   # half the samples, the header still claiming all of them
    a = read_wav(cut)
    assert len(a.samples) == RATE // 4


def test_a_missing_file_and_a_directory_are_errors_too(tmp_path) -> None:
    with pytest.raises(AudioError, match="no such file"):
        read_wav(tmp_path / "nope.wav")
    with pytest.raises(AudioError) as err:
        read_wav(tmp_path)
    assert err.value.code == "not_audio"


def test_non_finite_samples_are_not_audio() -> None:
    with pytest.raises(AudioError) as err:
        from_samples(np.array([0.1, np.nan, 0.2]), RATE)
    assert err.value.code == "not_audio"


def test_streaming_resampler_matches_one_shot_whatever_the_blocks() -> None:
    x = np.random.default_rng(0).standard_normal(30_000).astype(np.float32) * 0.1
    whole = resample(x, 44100, RATE)
    r = Resampler(44100, RATE)
    sizes = [1, 7, 441, 1000, 5000]
    parts, i, k = [], 0, 0
    while i < len(x):
        parts.append(r.process(x[i:i + sizes[k % len(sizes)]]))
        i += sizes[k % len(sizes)]
        k += 1
    parts.append(r.flush())
    assert np.allclose(np.concatenate(parts), whole, atol=1e-6)
    assert len(whole) == len(x) * RATE // 44100


def test_speech_bounds_find_the_loud_part() -> None:
    x = np.concatenate([np.zeros(RATE // 2), tone(RATE, 1.0), np.zeros(RATE // 2)]).astype(np.float32)
    lo, hi = speech_bounds(x)
    assert abs(lo - RATE // 2) <= 160 and abs(hi - 3 * RATE // 2) <= 160


class _Host:
    """What the wav source needs of the recogniser: a clock, a queue and an error counter."""

    def __init__(self) -> None:
        from common.clock import WorldClock

        self.clock = WorldClock(20.0)
        self.chunks: list = []
        self.errors: list[tuple[str, str]] = []

    def submit(self, chunk) -> None:  # noqa: ANN001
        self.chunks.append(chunk)

    def source_error(self, code: str, detail: str) -> None:
        self.errors.append((code, detail))


def test_the_wav_source_plays_an_extensible_file_and_reports_an_empty_one(tmp_path) -> None:
    from services.speech.config import SpeechSettings, WavSettings
    from services.speech.sources.wav import WavSource

    ext, empty, junk = tmp_path / "ext.wav", tmp_path / "empty.wav", tmp_path / "junk.wav"
    ext.write_bytes(riff((b"fmt ", extensible_fmt(48000, 4, 24)), (b"data", pcm_bytes(np.repeat(tone(48000)[:, None], 4, axis=1), 3))))
    empty.write_bytes(b"")
    junk.write_bytes(b"not a wav file")
    host = _Host()
    src = WavSource(host, SpeechSettings(recognizer="pocketsphinx", source="wav", wav=WavSettings(files=[ext, empty, junk])))
    src.start()
    assert [c.stream.meta["file"] for c in host.chunks] == [str(ext)]
    assert len(host.chunks[0].samples()) >= RATE // 2
    assert [code for code, _ in host.errors] == ["empty", "not_audio"]
    assert all(detail for _, detail in host.errors)
