"""The actuation service: validates, queues and performs behaviour commands, and reports them.

One behaviour at a time. A behaviour is validated (refused with a reason if it cannot be
performed), its non-verbal part goes to the robot driver, its utterance to the voice; it is
reported ``started`` once its real length is known (the synthesised audio's length, or the
gesture's if longer) and ``completed`` when that much world time has passed since its first
audio sample. A newer urgent command interrupts; a stop halts at once. If deliberation
disappears mid-game the robot finishes what it is saying, says a short neutral line once, and
waits. See ``docs/actuation.md``.
"""

from __future__ import annotations

import logging
import os
import re
import shutil
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from common import topics
from common.clock import WorldClock
from common.config import ConfigError
from common.messages.actuation import ActionStatus, FaceFrame
from common.messages.base import DecodeError, Envelope, decode_envelope, now_ns
from common.messages.deliberation import BehaviourCommand, GameEvent, StopCommand
from common.service import Service, on
from services.actuation.config import ActuationConfig
from services.actuation.drivers import DRIVERS
from services.actuation.drivers.base import DriverContext, Performance, RobotDriver
from services.actuation.limits import gesture_time, validate, voice_params
from services.actuation.speech import SINKS, SYNTHESISERS
from services.actuation.speech.base import AudioSink, SpeechError
from services.actuation.speech.device import output_device
from services.actuation.speech.voice import LEVEL_HOP_S, SpeechJob, SpeechResult, Voice
from services.actuation.timing import behaviour_duration, performed_duration

log = logging.getLogger(__name__)

_RUN_DIR = re.compile(r"^\d{8}-\d{6}-\d+$")


@dataclass
class _Running:
    cmd: BehaviourCommand
    gesture_s: float
    sent: dict[str, Any]
    clipped: dict[str, list[float]]
    job: SpeechJob | None = None
    speech: SpeechResult | None = None
    start_ns: int | None = None
    duration_s: float | None = None
    timers: list[Any] = field(default_factory=list)
    synth_timer: Any = None


class ActuationService(Service):
    """Performs one behaviour at a time; urgent commands interrupt, a stop halts at once."""

    name = "actuation"
    config_class = ActuationConfig
    outputs = (topics.ACTUATION_ACTIONS, topics.ACTUATION_FACE)
    watches = ("deliberation",)

    config: ActuationConfig

    # -- lifecycle -----------------------------------------------------------------------------
    def configure(self) -> None:
        """Build the robot driver, the synthesiser and the audio output named in config.

        Nothing is written yet: this run's folder is created when the first file is.

        Raises:
            ConfigError: for an unknown backend name, a missing program or package, or a pause
                line that would itself be refused.
        """
        s = self.settings = self.config.actuation
        self.clock = WorldClock(self.config.common.time_scale)
        root = s.output_dir or (self.config.common.data_dir / "actuation")
        self.output_root = Path(root)
        self.run_dir = self.output_root / f"{time.strftime('%Y%m%d-%H%M%S')}-{os.getpid()}"
        ctx = DriverContext(settings=s, out_dir=self.run_dir, emit_frame=self._emit_frame,
                            time_scale=self.config.common.time_scale)
        self.driver: RobotDriver = DRIVERS.load(s.driver)(ctx)
        self.audio_name = "none"
        self.audio_note = ""
        self.voice: Voice | None = None
        if s.tts != "none":
            if s.tts not in SYNTHESISERS.names:
                raise ConfigError(f"unknown speech synthesiser backend {s.tts!r}; valid: "
                                  f"{', '.join(sorted([*SYNTHESISERS.names, 'none']))}")
            try:
                synth = SYNTHESISERS.load(s.tts)(s)
                sink = self._make_sink()
            except SpeechError as exc:
                raise ConfigError(str(exc)) from None
            self.voice = Voice(synth, sink, self.call_soon_threadsafe, s.limits.max_speech_s)
        self.queue: deque[BehaviourCommand] = deque()
        self.current: _Running | None = None
        self.game_id: str | None = None
        self.orphaned = False
        self._pauses = 0
        problem = validate(self._pause_command(), s)
        if problem is not None:
            raise ConfigError(f"actuation.pause_line would be refused: {problem}")

    def _make_sink(self) -> AudioSink:
        s = self.settings
        name = s.audio
        if name == "auto":
            device = output_device()
            name = "device" if device is not None else "wav"
            self.audio_note = f"sound device {device}" if device else "no sound device: WAV files"
        self.audio_name = name
        return SINKS.load(name)(s, self.run_dir / "audio")

    def backends(self) -> dict[str, str]:
        """The driver, synthesiser and audio output in use."""
        return {"driver": self.settings.driver, "tts": self.settings.tts, "audio": self.audio_name}

    def status_notes(self) -> list[str]:
        """Where speech and face frames go, and whether the robot is waiting for deliberation."""
        notes = []
        if self.voice is not None:
            where = {"wav": f"WAV files in {self.run_dir / 'audio'}", "device": "the sound device",
                     "none": "nowhere (discarded)"}.get(self.audio_name, self.audio_name)
            notes.append(f"speech: {self.settings.tts} to {where}" + (f" ({self.audio_note})" if self.audio_note else ""))
            if self.config.common.time_scale != 1.0:
                notes.append(f"time scale {self.config.common.time_scale:g}: each utterance completes after its "
                             "audio length divided by the time scale")
        else:
            notes.append("speech: not synthesised; durations estimated from the words")
        if self.settings.driver == "virtual" and self.settings.face.save != "none":
            notes.append(f"face frames in {self.run_dir / 'face'}")
        if self.orphaned:
            notes.append("deliberation is gone: said the pause line, waiting for it")
        return notes

    def on_start(self) -> None:
        """Tidy old run folders, say where output goes, and show the resting face."""
        self._prune_runs()
        for note in self.status_notes():
            log.info("%s", note)
        self._safe(self.driver.rest)

    def on_stop(self) -> None:
        """Abandon the queue and the current action, and release the voice and the driver."""
        for dropped in self.queue:
            self._report(dropped, "interrupted", error="actuation stopping")
        self.queue.clear()
        if self.current is not None:
            self._finish("interrupted", error="actuation stopping")
        if self.voice is not None:
            self.voice.close()
        self.driver.close()

    def _prune_runs(self) -> None:
        try:
            runs = sorted(p for p in self.output_root.iterdir()
                          if p.is_dir() and _RUN_DIR.match(p.name) and p != self.run_dir)
        except OSError:
            return
        for old in runs[: max(0, len(runs) - (self.settings.keep_runs - 1))]:
            shutil.rmtree(old, ignore_errors=True)

    # -- inputs --------------------------------------------------------------------------------
    @on(topics.DELIB_BEHAVIOUR)
    def command(self, cmd: BehaviourCommand, env: Envelope) -> None:
        """Validate a behaviour command, then queue it (or interrupt for an urgent one)."""
        problem = validate(cmd, self.settings)
        if problem is not None:
            self._refuse(cmd.command_id, problem, cmd, env.src)
            return
        running = self.current.cmd.command_id if self.current is not None else None
        if cmd.command_id == running or any(c.command_id == cmd.command_id for c in self.queue):
            # Not performed twice, and not answered either: a report would name the first one,
            # whose sender would take it for that command's end.
            self.counters["commands.duplicate"] += 1
            log.warning("ignored command %s from %s: one with that id is already running or queued",
                        cmd.command_id, env.src)
            return
        if cmd.urgent:
            for dropped in self.queue:
                self._report(dropped, "interrupted", error="superseded by an urgent command")
            self.queue.clear()
            if self.current is not None:
                self._finish("interrupted", error="superseded by an urgent command", then_next=False)
        if len(self.queue) >= self.settings.max_queue:
            self._refuse(cmd.command_id, f"queue full ({self.settings.max_queue})", cmd, env.src)
            return
        self.queue.append(cmd)
        self._next()

    @on(topics.DELIB_STOP)
    def halt(self, msg: StopCommand, env: Envelope) -> None:
        """Stop now: silence the voice, halt the robot, drop the queue (or end one command only)."""
        if msg.command_id is not None:
            self._cut_short(msg.command_id, msg.reason)
            return
        self.counters["stops"] += 1
        for dropped in self.queue:
            self._report(dropped, "interrupted", error=f"stop: {msg.reason}")
        self.queue.clear()
        if self.current is not None:
            self._finish("interrupted", error=f"stop: {msg.reason}", halted=True)
        self.driver.halt()

    @on(topics.DELIB_GAME)
    def game(self, msg: GameEvent, env: Envelope) -> None:
        """Follow whether a game is under way (what the robot does if deliberation goes)."""
        self.game_id = msg.game_id if msg.event == "started" else None

    def on_peer(self, service: str, alive: bool) -> None:
        """Deliberation gone mid-game: finish the sentence, say the pause line once, wait."""
        if service != "deliberation":
            return
        if alive:
            if self.orphaned:
                log.info("deliberation is back")
                # Back before the pause line began: it is not said (it would announce a break
                # that is not happening); one being said is finished.
                waiting = [c for c in self.queue if c.behaviour == "safety.pause"]
                for c in waiting:
                    self.queue.remove(c)
                    self._report(c, "interrupted", error="deliberation is back")
            self.orphaned = False
            return
        if self.orphaned or (self.game_id is None and self.current is None and not self.queue):
            return
        self.orphaned = True
        self.counters["deliberation_lost"] += 1
        log.warning("deliberation is gone mid-game: finishing the current behaviour, then pausing")
        for dropped in self.queue:
            self._report(dropped, "interrupted", error="deliberation is gone")
        self.queue.clear()
        self.queue.append(self._pause_command())
        self._pauses += 1
        self._next()

    def _pause_command(self) -> BehaviourCommand:
        return BehaviourCommand(command_id=f"actuation-pause-{self._pauses + 1}", game_id=self.game_id or "",
                                behaviour="safety.pause", utterance=self.settings.pause_line, emotion="neutral")

    def _reject(self, where: str, key: str, payload: bytes, err: DecodeError) -> None:
        super()._reject(where, key, payload, err)
        # The base class counts and logs undecodable input. Deliberation waits for an end report
        # of the command it sent, so an invalid command (an utterance over the contract's length)
        # that still names itself is answered "rejected" with the reason.
        if where != "message" or err.reason != "invalid" or key != topics.DELIB_BEHAVIOUR.key(self.robot):
            return
        try:
            env, data = decode_envelope(payload)
        except DecodeError:
            return
        cid = data.get("command_id")
        if isinstance(cid, str) and 0 < len(cid) <= 64:
            behaviour = data.get("behaviour")
            self.counters["rejected.command"] += 1
            self.counters["actions.rejected"] += 1
            self.publish(topics.ACTUATION_ACTIONS, ActionStatus(
                command_id=cid, status="rejected", behaviour=behaviour[:64] if isinstance(behaviour, str) else "",
                t_ns=now_ns(), error=f"invalid command: {err.detail}"))

    # -- execution -----------------------------------------------------------------------------
    def _refuse(self, command_id: str, problem: str, cmd: BehaviourCommand, src: str) -> None:
        self.counters["rejected.command"] += 1
        log.warning("rejected command %s from %s: %s", command_id, src, problem)
        self._report(cmd, "rejected", error=problem)

    def _next(self) -> None:
        if self.current is not None or not self.queue:
            return
        cmd = self.queue.popleft()
        s = self.settings
        gesture_s, clipped = gesture_time(cmd.gesture, s)
        act = Performance(command_id=cmd.command_id, behaviour=cmd.behaviour, utterance=cmd.utterance,
                          emotion=cmd.emotion, gesture=cmd.gesture, gesture_s=gesture_s, cell=cmd.cell, face=cmd.face)
        try:
            sent = self.driver.perform(act)
        except Exception as exc:  # noqa: BLE001 - a driver fault fails this command, not the service
            log.exception("driver failed on %s", cmd.command_id)
            self._report(cmd, "failed", error=f"driver: {exc}")
            self.call_later(0.0, self._next)
            return
        run = _Running(cmd, gesture_s, {"driver": self.driver.name, **sent.values}, {**clipped, **sent.clipped})
        self.current = run
        if self.voice is None:
            speech = behaviour_duration(cmd.model_copy(update={"gesture": "none"}), s)
            self._begin(run, time.time_ns(), max(speech, gesture_s))
            return
        params, vclipped = voice_params(cmd.emotion, s)
        run.clipped.update(vclipped)
        run.sent["voice"] = {"tts": s.tts, "audio": self.audio_name, "rate": params.rate, "pitch": params.pitch,
                             "volume": params.volume}
        run.job = self.voice.say(cmd.command_id, cmd.utterance, params, self._spoken)
        run.synth_timer = self.call_later(s.limits.synth_timeout_s, lambda: self._synth_timeout(run))

    def _synth_timeout(self, run: _Running) -> None:
        if self.current is not run or run.start_ns is not None:
            return
        limit = self.settings.limits.synth_timeout_s
        last = run.job.progressed if run.job is not None else None
        quiet = time.monotonic() - last if last is not None else None
        if quiet is not None and quiet < limit:
            # Still streaming (a slow engine on a long line, its audio already playing): only an
            # engine that hands over nothing for the whole limit is given up on.
            run.synth_timer = self.call_later(limit - quiet, lambda: self._synth_timeout(run))
            return
        self.counters["speech.timeouts"] += 1
        why = "synthesis took over" if last is None else "the synthesiser gave no audio for"
        self._finish("failed", error=f"speech: {why} {limit:g} s")

    def _spoken(self, job: SpeechJob, res: SpeechResult) -> None:
        run = self.current
        if run is None or run.job is not job or res.cancelled:
            return  # an utterance that was cancelled: its behaviour has already been reported
        run.speech = res
        self.counters["speech.utterances"] += 1
        if res.error is not None:
            self.counters["speech.failed"] += 1
            self._finish("failed", error=f"speech: {res.error}")
            return
        if res.cut_at_s is not None:
            run.sent["speech_cut_at_s"] = res.cut_at_s
        start = res.first_sample_ns if res.first_sample_ns is not None else time.time_ns()
        self._begin(run, start, performed_duration(res.audio_s, run.gesture_s))

    def _begin(self, run: _Running, start_ns: int, duration_s: float) -> None:
        if run.synth_timer is not None:
            run.synth_timer.cancel()
        run.start_ns, run.duration_s = start_ns, duration_s
        end_ns = start_ns + int(self.clock.wall_delay(duration_s) * 1e9)
        run.timers.append(self.call_later(max(0.0, (end_ns - time.time_ns()) / 1e9), self._completed))
        fps = self.settings.face.fps
        if self.driver.animates and fps > 0 and run.speech is not None and run.speech.levels:
            run.timers.append(self.every(1.0 / fps, self._animate))
        self._report(run.cmd, "started", duration_s=duration_s, run=run, t_ns=start_ns)

    def _completed(self) -> None:
        self._finish("completed")

    def _animate(self) -> None:
        run = self.current
        if run is None or run.start_ns is None or run.speech is None:
            return
        audio_pos = (time.time_ns() - run.start_ns) / 1e9 * self.clock.time_scale
        i = int(audio_pos / LEVEL_HOP_S)
        levels = run.speech.levels
        self.driver.speak(levels[i] if 0 <= i < len(levels) else 0.0)

    def _cut_short(self, command_id: str, reason: str) -> None:
        """End ``command_id`` only: cut short and back to rest if it is running, dropped if it waits."""
        self.counters["cut_short"] += 1
        if self.current is not None and self.current.cmd.command_id == command_id:
            self._finish("interrupted", error=f"cut short: {reason}")
            return
        for cmd in list(self.queue):
            if cmd.command_id == command_id:
                self.queue.remove(cmd)
                self._report(cmd, "interrupted", error=f"cut short: {reason}")
                return
        self.counters["cut_short.already_ended"] += 1

    def _finish(self, status: str, error: str | None = None, halted: bool = False, then_next: bool = True) -> None:
        run = self.current
        if run is None:
            return
        self.current = None
        for t in [*run.timers, run.synth_timer]:
            if t is not None:
                t.cancel()
        if self.voice is not None and run.job is not None:
            if status != "completed":
                self.voice.cancel(run.job)
            elif self.clock.time_scale != 1.0:
                # Faster than real time the device is still playing: the behaviour is over.
                self.voice.sink.halt()
        if not halted:
            self._safe(self.driver.rest)
        if status == "completed":
            elapsed = run.duration_s
        elif run.start_ns is None:
            elapsed = 0.0
        else:
            elapsed = min(run.duration_s or 0.0, max(0.0, (time.time_ns() - run.start_ns) / 1e9 * self.clock.time_scale))
        self._report(run.cmd, status, duration_s=elapsed, error=error, run=run)
        if then_next:
            self._next()

    def _emit_frame(self, frame: FaceFrame) -> None:
        if self.state in ("active", "stopping"):
            self.publish(topics.ACTUATION_FACE, frame)

    def _report(self, cmd: BehaviourCommand, status: str, duration_s: float | None = None, error: str | None = None,
                run: _Running | None = None, t_ns: int | None = None) -> None:
        self.counters[f"actions.{status}"] += 1
        extra: dict[str, Any] = {}
        if run is not None:
            extra = {"sent": run.sent, "clipped": run.clipped}
            sp = run.speech
            if sp is not None and sp.error is None:
                extra.update(audio_s=round(sp.audio_s, 4), audio_start_ns=sp.first_sample_ns, audio_file=sp.file)
        self.publish(
            topics.ACTUATION_ACTIONS,
            ActionStatus(
                command_id=cmd.command_id,
                status=status,  # type: ignore[arg-type]
                behaviour=cmd.behaviour,
                utterance=cmd.utterance,
                emotion=cmd.emotion,
                gesture=cmd.gesture,
                cell=cmd.cell,
                face=cmd.face,
                params=cmd.params,
                t_ns=t_ns if t_ns is not None else now_ns(),
                duration_s=None if duration_s is None else round(duration_s, 4),
                error=error,
                **extra,
            ),
        )
