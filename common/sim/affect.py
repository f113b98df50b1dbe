"""Latent stress and excitement over time, and the heart rate they drive."""

from __future__ import annotations

import math
import random
from dataclasses import dataclass

from common.sim.profile import PersonProfile


def _clip01(x: float) -> float:
    return min(1.0, max(0.0, x))


@dataclass(frozen=True)
class _Anchor:
    t: float
    stress: float
    excitement: float
    idle: bool


class Affect:
    """Stress and excitement as closed-form functions of time between events.

    State changes only at events (a mismatch, a match, a robot behaviour, the start or end of
    an idle spell); between them both levels relax exponentially, so querying at any time is
    exact and has no side effects. That keeps the person's behaviour independent of how
    often anyone samples the heart rate.

    Args:
        profile: Rates and gains.
        t0: World time of the initial state.
    """

    def __init__(self, profile: PersonProfile, t0: float) -> None:
        self._p = profile
        self._a = _Anchor(t0, profile.initial_stress, 0.0, False)

    @property
    def idle(self) -> bool:
        """True while an idle spell pulls stress upwards."""
        return self._a.idle

    def at(self, t: float) -> tuple[float, float]:
        """``(stress, excitement)`` at world time ``t`` (times before the last event read as it)."""
        a, p = self._a, self._p
        dt = max(0.0, t - a.t)
        excitement = a.excitement * math.exp(-p.excitement_decay_per_s * dt)
        # ds/dt = up * (1 - s) - decay * s, with up > 0 only while idle.
        up = p.stress_gain_idle_per_s if a.idle else 0.0
        rate = p.stress_decay_per_s + up
        target = up / rate if rate > 0 else a.stress
        stress = target + (a.stress - target) * math.exp(-rate * dt)
        return _clip01(stress), _clip01(excitement)

    def _rebase(self, t: float, stress: float, excitement: float, idle: bool) -> None:
        self._a = _Anchor(max(t, self._a.t), _clip01(stress), _clip01(excitement), idle)

    def mismatch(self, t: float, *, confident: bool = False) -> None:
        """A round ended without a match; ``confident`` if the person expected one."""
        s, e = self.at(t)
        s += self._p.stress_gain_mismatch * (1.0 - s)
        if confident:
            s += self._p.stress_gain_false_recall * (1.0 - s)
        self._rebase(t, s, e, self._a.idle)

    def match(self, t: float) -> None:
        """A round ended with a match."""
        s, e = self.at(t)
        p = self._p
        self._rebase(
            t,
            s * (1.0 - p.stress_relief_match),
            e + p.excitement_gain_match * (1.0 - e),
            self._a.idle,
        )

    def add_stress(self, t: float, gain: float) -> None:
        """Add ``gain`` of the headroom to stress (e.g. an unanswered question)."""
        s, e = self.at(t)
        self._rebase(t, s + gain * (1.0 - s), e, self._a.idle)

    def relieve(self, t: float, strength: float) -> None:
        """Remove ``strength`` of the stress; a negative strength adds that much of the headroom."""
        s, e = self.at(t)
        s = s * (1.0 - strength) if strength >= 0 else s + (-strength) * (1.0 - s)
        self._rebase(t, s, e, self._a.idle)

    def set_idle(self, t: float, idle: bool) -> None:
        """Start or end an idle spell at ``t``."""
        s, e = self.at(t)
        self._rebase(t, s, e, idle)


class HeartRateModel:
    """A heart-rate sensor on the person, sampled at arbitrary (normally 2 Hz) times.

    HR = resting + drift + wander + RSA + lagged(stress and excitement gains) + noise, with
    dropouts and missed/extra-beat spikes like an ear-clip sensor's. The lag and the wander are
    integrated between successive samples, so samples are meant to come in time order; a
    sample earlier than the previous one reuses the previous state.

    Args:
        profile: Heart-rate parameters.
        affect: The person's latent stress and excitement.
        rng: Dedicated random stream for noise and artefacts.
        t0: World time at which the drift starts.
    """

    def __init__(
        self, profile: PersonProfile, affect: Affect, rng: random.Random, t0: float
    ) -> None:
        self._p = profile
        self._affect = affect
        self._rng = rng
        self._t0 = t0
        self._t_last: float | None = None
        self._wander = rng.normalvariate(0.0, profile.hr_wander_bpm)
        self._rsa_phase = rng.uniform(0.0, 2.0 * math.pi)
        self._arousal_bpm = 0.0
        self.true_bpm: float | None = None
        """The last sample's noise- and artefact-free heart rate."""

    @property
    def arousal_bpm(self) -> float:
        """The last sample's rise due to stress and excitement, as the heart follows it (lagged)."""
        return self._arousal_bpm

    def arousal_target_bpm(self, t: float) -> float:
        """The rise that stress and excitement at ``t`` drive, before the heart's lag."""
        return self._target(t)

    def _target(self, t: float) -> float:
        s, e = self._affect.at(t)
        k = self._p.hr_arousal_exponent
        return self._p.stress_hr_gain_bpm * s**k + self._p.excitement_hr_gain_bpm * e**k

    def sample(self, t: float) -> float | None:
        """One sensor reading at world time ``t`` in bpm, or ``None`` for a dropout."""
        p, rng = self._p, self._rng
        if self._t_last is None:
            self._arousal_bpm = self._target(t)
            self._t_last = t
        dt = t - self._t_last
        if dt > 0:
            keep = math.exp(-dt / p.hr_wander_tau_s)
            self._wander = self._wander * keep + p.hr_wander_bpm * math.sqrt(
                1.0 - keep * keep
            ) * rng.normalvariate(0.0, 1.0)
            follow = 1.0 - math.exp(-dt / p.hr_response_tau_s)
            self._arousal_bpm += (self._target(t) - self._arousal_bpm) * follow
            self._t_last = t
        rsa = p.rsa_amplitude_bpm * math.sin(2.0 * math.pi * p.rsa_freq_hz * t + self._rsa_phase)
        drift = p.hr_drift_bpm_per_min * (t - self._t0) / 60.0
        self.true_bpm = p.resting_hr_bpm + drift + self._wander + rsa + self._arousal_bpm
        # Artefact draws happen on every sample so that the random stream does not depend on them.
        noise = rng.normalvariate(0.0, 1.0) * p.hr_noise_bpm
        dropout = rng.random() < p.dropout_rate
        spike = rng.random() < p.spike_rate
        missed_beat = rng.random() < 0.5
        if dropout:
            return None
        bpm = self.true_bpm + noise
        if spike:
            # A missed beat doubles one interval (HR halves); an extra beat nearly halves it.
            bpm *= 0.5 if missed_beat else 1.9
        return bpm
