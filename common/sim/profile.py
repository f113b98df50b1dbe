"""Person profiles: every number of the simulated person, loaded from a data file.

The paper's user-simulation tables did not survive (``paper/NOTES.md`` sections 3 and 7), so
every number here is the project's own estimate. The estimates live in the YAML files of
``common/sim/profiles/`` with the reasons for them; this module only declares and checks them,
and holds no numeric defaults of its own.
"""

from __future__ import annotations

import math
import random
from pathlib import Path
from typing import Annotated, Any

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator
from pydantic_core import ErrorDetails, InitErrorDetails

from common.sim.acts import BEHAVIOUR_FAMILIES, QUESTION_INTENTS

PROFILE_DIR: Path = Path(__file__).parent / "profiles"
"""Folder of the bundled profiles (``<name>.yaml``)."""

Probability = Annotated[float, Field(ge=0.0, le=1.0)]
Rate = Annotated[float, Field(ge=0.0)]
Seconds = Annotated[float, Field(gt=0.0)]

_LOGNORMAL_TAIL_SIGMAS = 3.0


class LogNormal(BaseModel):
    """A log-normal duration in seconds, given by its median and log-space sigma.

    Human response times are right-skewed; a log-normal is the usual simple fit.
    Samples are capped at three sigmas above the median so that one draw cannot stall a game.

    Parameters:
        median_s: Median duration in seconds.
        sigma: Standard deviation of the log duration (0 gives a constant).
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    median_s: Seconds
    sigma: Annotated[float, Field(ge=0.0, le=2.0)]

    def sample(self, rng: random.Random) -> float:
        """Draw one duration in seconds."""
        z = min(rng.normalvariate(0.0, 1.0), _LOGNORMAL_TAIL_SIGMAS)
        return self.median_s * math.exp(self.sigma * z)


class PersonProfile(BaseModel):
    """Everything that makes one simulated person behave as they do.

    Stress and excitement are latent levels in [0, 1]. Between events stress decays
    exponentially (and, during an idle spell, is pulled upwards); a mismatch adds
    ``stress_gain_mismatch * (1 - stress)``, a match adds ``excitement_gain_match *
    (1 - excitement)`` and removes ``stress_relief_match`` of the stress. A robot behaviour of
    family ``f`` removes ``relief[f]`` of the stress (a negative value adds stress instead).

    Parameters:
        name: Profile name (the file stem of a bundled profile).
        description: Who this person is meant to be.
        resting_hr_bpm: Heart rate at rest, before the game.
        hr_noise_bpm: Standard deviation of the white noise on each sample.
        hr_drift_bpm_per_min: Linear drift of the resting rate over the session (negative
            when the person settles down).
        hr_wander_bpm: Stationary standard deviation of the slow random wander
            (Ornstein-Uhlenbeck) of the resting rate.
        hr_wander_tau_s: Time constant of that wander.
        rsa_amplitude_bpm: Amplitude of respiratory sinus arrhythmia.
        rsa_freq_hz: Breathing frequency that drives it.
        hr_response_tau_s: Time constant with which heart rate follows stress and excitement.
        stress_hr_gain_bpm: Heart-rate rise at stress 1.
        excitement_hr_gain_bpm: Heart-rate rise at excitement 1.
        hr_arousal_exponent: Shape of the heart-rate response: the rise is
            ``gain * level ** exponent``, so above 1 mild stress barely shows while strong
            stress shows clearly.
        dropout_rate: Probability that one sample is missing (``None``).
        spike_rate: Probability that one sample is an artefact (a missed or extra beat).
        memory_capacity: How many card locations the person can hold at once.
        recall_prob: Probability of retrieving a location just seen.
        forgetting_rate_per_s: Exponential decay rate of that probability, per second since
            the card was last seen (divided by the number of times it was seen).
        location_confusion_prob: Probability that a retrieved location is off by one cell.
        think_time_s: Time from the end of a round to the first flip of the next.
        flip_gap_s: Time between the first and the second flip of a round.
        look_time_s: Time spent looking at an unmatched pair before flipping it back.
        remove_delay_s: Time from a match to removing the pair.
        reaction_s: Time to act on a robot instruction or answer, after the robot finishes.
        reply_delay_s: Time to answer a yes/no question, after the robot finishes.
        turn_gap_s: Silence left after the robot stops before the person starts talking.
        idle_prob: Probability, per round, of an idle spell before it.
        idle_duration_s: Length of an idle spell that no robot behaviour ends.
        break_prob: Probability, per round, of asking for a break.
        break_duration_s: Length of a break.
        done_prob: Probability, per round, of saying they want to stop.
        done_resume_s: How long after saying so the person carries on unprompted.
        help_question_prob: Base probability of a help question at a decision point.
        help_stress_gain: Extra help-question probability per unit of stress.
        help_stuck_prob: Extra probability when the person knows they saw the card but cannot
            recall where.
        help_answer_timeout_s: How long the person waits for an answer before carrying on.
        faded_trace_strength: A seen card whose recall probability is below this has "faded":
            the person may ask what was there.
        question_mix_round_start: Relative weights of the question intents asked before the
            first flip (``recall`` needs a faded card to ask about).
        question_mix_stuck: Weights with one card up when the person knows they saw its
            partner but cannot recall where.
        question_mix_unsure: Weights with one card up otherwise.
        answer_accuracy: Probability that a yes/no answer to a confirmation is the true one.
        initial_stress: Stress level at the start.
        stress_gain_mismatch: Stress added by a mismatch (fraction of the remaining headroom).
        stress_gain_false_recall: Further stress when the person was sure of the second card
            (they recalled it, or the robot pointed to it) and it did not match.
        stress_decay_per_s: Exponential decay rate of stress.
        stress_gain_idle_per_s: Rate at which an idle (confused) spell pulls stress up.
        stress_gain_unanswered: Stress added when a help question goes unanswered.
        stress_relief_match: Fraction of stress a match takes away.
        excitement_gain_match: Excitement added by a match (fraction of the headroom).
        excitement_decay_per_s: Exponential decay rate of excitement.
        stress_threshold: Stress at which the person, with no excitement, is in high arousal
            (ground truth). Arousal is one axis to which both contribute: it is high when
            ``(stress / stress_threshold) ** k + (excitement / excitement_threshold) ** k > 1``
            with ``k = hr_arousal_exponent`` (:meth:`SimulatedPerson.true_state`).
        excitement_threshold: Excitement at which the person, with no stress, is in high
            arousal.
        relief: Hidden preference: fraction of stress removed by each robot behaviour family.
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    name: Annotated[str, Field(min_length=1)]
    description: str = ""

    resting_hr_bpm: Annotated[float, Field(ge=30.0, le=150.0)]
    hr_noise_bpm: Rate
    hr_drift_bpm_per_min: Annotated[float, Field(ge=-5.0, le=5.0)]
    hr_wander_bpm: Rate
    hr_wander_tau_s: Seconds
    rsa_amplitude_bpm: Rate
    rsa_freq_hz: Annotated[float, Field(gt=0.0, le=1.0)]
    hr_response_tau_s: Seconds
    stress_hr_gain_bpm: Annotated[float, Field(ge=0.0, le=80.0)]
    excitement_hr_gain_bpm: Annotated[float, Field(ge=0.0, le=80.0)]
    hr_arousal_exponent: Annotated[float, Field(ge=1.0, le=4.0)]
    dropout_rate: Probability
    spike_rate: Probability

    memory_capacity: Annotated[int, Field(ge=0, le=16)]
    recall_prob: Probability
    forgetting_rate_per_s: Rate
    location_confusion_prob: Probability

    think_time_s: LogNormal
    flip_gap_s: LogNormal
    look_time_s: LogNormal
    remove_delay_s: LogNormal
    reaction_s: LogNormal
    reply_delay_s: LogNormal
    turn_gap_s: Rate

    idle_prob: Probability
    idle_duration_s: LogNormal
    break_prob: Probability
    break_duration_s: LogNormal
    done_prob: Probability
    done_resume_s: Seconds

    help_question_prob: Probability
    help_stress_gain: Rate
    help_stuck_prob: Probability
    help_answer_timeout_s: Seconds
    faded_trace_strength: Probability
    question_mix_round_start: dict[str, Annotated[float, Field(ge=0.0)]]
    question_mix_stuck: dict[str, Annotated[float, Field(ge=0.0)]]
    question_mix_unsure: dict[str, Annotated[float, Field(ge=0.0)]]
    answer_accuracy: Probability

    initial_stress: Probability
    stress_gain_mismatch: Probability
    stress_gain_false_recall: Probability
    stress_decay_per_s: Rate
    stress_gain_idle_per_s: Rate
    stress_gain_unanswered: Probability
    stress_relief_match: Probability
    excitement_gain_match: Probability
    excitement_decay_per_s: Rate
    stress_threshold: Annotated[float, Field(gt=0.0, lt=1.0)]
    excitement_threshold: Annotated[float, Field(gt=0.0, lt=1.0)]
    relief: dict[str, Annotated[float, Field(ge=-1.0, le=1.0)]]

    @field_validator("relief")
    @classmethod
    def _relief_names_families(cls, value: dict[str, float]) -> dict[str, float]:
        unknown = sorted(set(value) - BEHAVIOUR_FAMILIES)
        if unknown:
            raise ValueError(
                f"unknown behaviour families {unknown}; "
                f"expected some of {sorted(BEHAVIOUR_FAMILIES)}"
            )
        return value

    @field_validator("question_mix_round_start", "question_mix_stuck", "question_mix_unsure")
    @classmethod
    def _mix_names_questions(cls, value: dict[str, float]) -> dict[str, float]:
        unknown = sorted(set(value) - QUESTION_INTENTS)
        if unknown:
            raise ValueError(
                f"unknown question intents {unknown}; expected some of {sorted(QUESTION_INTENTS)}"
            )
        if not any(w > 0 for w in value.values()):
            raise ValueError("at least one question intent needs a positive weight")
        return value

    def with_changes(self, **changes: Any) -> PersonProfile:
        """A validated copy with some fields replaced (``model_copy`` would skip validation)."""
        return PersonProfile.model_validate({**self.model_dump(), **changes})

    @classmethod
    def from_file(cls, path: str | Path) -> PersonProfile:
        """Load and validate a profile from a YAML or JSON file.

        Raises:
            pydantic.ValidationError: If a field is missing, unknown or out of range; the error
                names the field and its title names the file.
            ValueError: If the file does not hold a mapping.
        """
        path = Path(path)
        data = yaml.safe_load(path.read_text(encoding="utf-8"))  # JSON is a subset of YAML
        if not isinstance(data, dict):
            raise ValueError(
                f"{path}: a profile file holds a mapping of fields, got {type(data).__name__}"
            )
        try:
            return cls.model_validate(data)
        except ValidationError as err:
            # Re-titled so the message says which file is wrong, not only which field.
            raise ValidationError.from_exception_data(
                title=f"PersonProfile from {path}",
                line_errors=[_init_details(e) for e in err.errors()],
            ) from None


def _init_details(error: ErrorDetails) -> InitErrorDetails:
    details = InitErrorDetails(type=error["type"], loc=error["loc"], input=error["input"])
    if "ctx" in error:
        details["ctx"] = error["ctx"]
    return details


def available_profiles() -> list[str]:
    """Names of the bundled profiles, sorted."""
    return sorted(p.stem for p in PROFILE_DIR.glob("*.yaml"))


def load_profile(name_or_path: str | Path) -> PersonProfile:
    """Load a bundled profile by name (``"default"``) or any profile file by path.

    Raises:
        ValueError: If the name is neither a bundled profile nor an existing file; the message
            lists the bundled names.
        pydantic.ValidationError: If the file is invalid.
    """
    path = Path(name_or_path)
    if path.suffix in {".yaml", ".yml", ".json"} or path.exists():
        return PersonProfile.from_file(path)
    bundled = PROFILE_DIR / f"{name_or_path}.yaml"
    if not bundled.exists():
        raise ValueError(
            f"no person profile named {str(name_or_path)!r}; "
            f"bundled profiles: {available_profiles()}"
        )
    return PersonProfile.from_file(bundled)
