"""The speech service's own checks of its settings (services/speech/service.py)."""

from __future__ import annotations

import logging

from services.speech.config import SpeechConfig, SpeechSettings
from services.speech.service import SpeechService


def _service(**speech) -> SpeechService:
    svc = SpeechService(SpeechConfig(speech=SpeechSettings(**speech)))
    svc.configure()
    return svc


def test_a_source_with_the_sim_recognizer_is_reported_as_ignored(caplog) -> None:
    with caplog.at_level(logging.WARNING, logger="services.speech.service"):
        svc = _service(recognizer="sim", source="microphone")
    assert any("speech.source 'microphone' is ignored" in r.getMessage() and "pocketsphinx" in r.getMessage()
               for r in caplog.records)
    assert "ignored" in svc.status_notes()[0] and "pocketsphinx" in svc.status_notes()[0]


def test_the_default_sim_source_with_the_sim_recognizer_says_nothing(caplog) -> None:
    with caplog.at_level(logging.WARNING, logger="services.speech.service"):
        svc = _service(recognizer="sim")
    assert not caplog.records and not any("ignored" in n for n in svc.status_notes())
