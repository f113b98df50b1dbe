"""``brian speech ...``: offline tools of the speech service.

- ``brian speech recognize FILE.wav...``: one JSON object per file on stdout, with every
  utterance found in it (N-best with words, per-word posteriors, confidences, intent, slots,
  or the reason it was rejected). A file that cannot be used gets ``"error"`` instead.
- ``brian speech grammar``: print the JSGF grammar generated from the language file.
- ``brian speech calibrate``: refit the confidence calibration on the synthetic training corpus.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Optional

import typer
from pydantic import ValidationError

from common.config import ConfigError, load_config

app = typer.Typer(add_completion=False, no_args_is_help=True, help="Offline tools of the speech service.")

ProfileOpt = Annotated[Optional[str], typer.Option("--profile", "-p", help="deploy/<profile>.yaml (default: local)")]


def _settings(profile: str | None, **overrides: object):
    """The profile's speech settings with the command line's ``overrides`` (None: not given).

    The overrides are validated like the config file's values (``model_copy`` would not), so
    ``--reject-below nan`` is refused instead of turning rejection off.
    """
    from services.speech.config import SpeechConfig

    try:
        s = load_config(SpeechConfig, "speech", profile=profile).speech
    except ConfigError as exc:
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(2) from None
    given = {k: v for k, v in overrides.items() if v is not None}
    try:
        return type(s).model_validate({**s.model_dump(), **given})
    except ValidationError as exc:
        for problem in exc.errors():
            loc = problem["loc"]
            where = f"--{str(loc[0]).replace('_', '-')} {problem['input']!r}: " if loc else ""
            typer.echo(f"error: {where}{problem['msg']}", err=True)
        raise typer.Exit(2) from None


@app.command()
def recognize(
    files: Annotated[list[Path], typer.Argument(help="WAV files (any rate and channel count: converted to 16 kHz mono)")],
    confidence: Annotated[Optional[str], typer.Option(help="calibrated, nbest or word_mean (default: the profile's)")] = None,
    reject_below: Annotated[Optional[float], typer.Option(help="Reject below this calibrated confidence")] = None,
    profile: ProfileOpt = None,
) -> None:
    """Recognise speech in WAV files; print one JSON object per file (exit 1 if any file failed)."""
    from services.speech.audio import AudioError, read_wav
    from services.speech.decoder import DecoderError
    from services.speech.pipeline import Pipeline

    if confidence is not None and confidence not in ("calibrated", "nbest", "word_mean"):
        typer.echo(f"error: --confidence must be calibrated, nbest or word_mean, not {confidence!r}", err=True)
        raise typer.Exit(2)
    settings = _settings(profile, confidence=confidence, reject_below=reject_below)
    try:
        pipeline = Pipeline(settings)
    except (DecoderError, ValueError) as exc:  # ConfigError is a ValueError
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(2) from None
    failed = 0
    for path in files:
        out: dict[str, object] = {"file": str(path)}
        try:
            audio = read_wav(path)
        except AudioError as exc:
            failed += 1
            out["error"] = {"code": exc.code, "message": str(exc)}
        else:
            out["duration_s"] = round(audio.duration_s, 3)
            out["warnings"] = audio.warnings()
            out["utterances"] = [r.to_json() for r in pipeline.recognise(audio)]
        typer.echo(json.dumps(out))
    if failed:
        raise typer.Exit(1)


@app.command()
def grammar(profile: ProfileOpt = None) -> None:
    """Print the JSGF grammar generated from services/speech/language.yaml for the profile's deck."""
    from services.speech.language import Language

    typer.echo(Language.load(_settings(profile).deck).jsgf(), nl=False)


@app.command()
def calibrate(
    out: Annotated[Optional[Path], typer.Option(help="Where to write (default: services/speech/calibration.json)")] = None,
) -> None:
    """Refit the confidence calibration on the training side of the synthetic corpus (a few minutes)."""
    from services.speech.calibrate import run

    run(out, log=typer.echo)
