# An older adult whose stress is eased mostly by clear instructions about what to do next
# (flip cards, flip back, remove the pair, re-engage); the paper's participants ranked
# instructions highest (Table 7, paper/NOTES.md section 7). Drifts off now and then.
#
# EVERY NUMBER IN THIS FILE IS THE PROJECT'S OWN ESTIMATE (see default.yaml for the reasons
# behind the shared values). Lines marked ## differ from default.yaml, with why.
name: relieved_by_instruction
description: disengages now and then; stress eased by instruction, hardly by help or encouragement

# --- heart rate ---------------------------------------------------------------------------
resting_hr_bpm: 76            ## a little higher than the default, still in the 60-80 bpm range
hr_noise_bpm: 1.0             # per-sample jitter of an ear-clip/finger PPG sensor at 2 Hz
hr_drift_bpm_per_min: -0.1    # people settle after sitting down: a slow fall of a few bpm per half hour
hr_wander_bpm: 1.5            # slow wander of the resting rate (vision_physio.md sec. 6 uses OU sigma 2)
hr_wander_tau_s: 60.0         # ... with a time constant of about a minute
rsa_amplitude_bpm: 1.5        # respiratory sinus arrhythmia is small in older adults (1-5 bpm range)
rsa_freq_hz: 0.25             # 15 breaths per minute
hr_response_tau_s: 2.0        # HR follows arousal within a few beats (vagal withdrawal is fast)
stress_hr_gain_bpm: 45.0      # rise = 45 * stress^2: +7 bpm at 0.4, +11 at 0.5, +16 at 0.6 (mental-stress rises are typically 5-15 bpm)
excitement_hr_gain_bpm: 25.0  # rise = 25 * excitement^2: +12 bpm at the 0.7 peak after a match, gone within ~15 s
hr_arousal_exponent: 2.0     # mild stress barely shows in HR against its natural variability; strong stress clearly does
dropout_rate: 0.01            # 1 % of samples missing (emWave-like, vision_physio.md sec. 6)
spike_rate: 0.008             # missed/extra-beat artefacts (0.5 % + 0.3 % in vision_physio.md)

# --- memory -------------------------------------------------------------------------------
memory_capacity: 6            # a few card locations at once; older adults' spatial span is about 4-6
recall_prob: 0.9              # a card just seen is nearly always recalled
forgetting_rate_per_s: 0.02   # after a minute unseen, recall drops to about 0.9 * 0.3 (0.9 * 0.55 if seen twice)
location_confusion_prob: 0.1   # a remembered card is sometimes placed one cell off

# --- timing (log-normal: median seconds, log-space sigma) ----------------------------------
think_time_s: {median_s: 3.0, sigma: 0.5}      # a few seconds to choose the next card
flip_gap_s: {median_s: 2.0, sigma: 0.4}        # look at the first card, then search
look_time_s: {median_s: 3.5, sigma: 0.5}    ## lingers over unmatched pairs (instruct.flip_back helps)
remove_delay_s: {median_s: 2.0, sigma: 0.3}    # pick up a found pair
reaction_s: {median_s: 0.8, sigma: 0.4}        # act on an instruction once the robot stops talking
reply_delay_s: {median_s: 0.9, sigma: 0.3}     # say yes/no after a question
turn_gap_s: 0.4                                # usual gap between conversational turns

# --- disengagement --------------------------------------------------------------------------
idle_prob: 0.1                              ## drifts off twice as often as the default
idle_duration_s: {median_s: 25.0, sigma: 0.4}  # long enough for the robot to notice and re-engage
break_prob: 0.01
break_duration_s: {median_s: 30.0, sigma: 0.3}
done_prob: 0.005                               # rarely says "I want to stop" ...
done_resume_s: 45.0                            # ... and carries on by themselves after a while

# --- help questions ---------------------------------------------------------------------------
help_question_prob: 0.04      # rarely asks when calm and nothing is on the tip of the tongue
help_stress_gain: 0.25        # at stress 0.6 the chance rises by 0.15
help_stuck_prob: 0.2          # "I saw the other apple somewhere..." prompts a question
help_answer_timeout_s: 10.0   # then gives up waiting and carries on
faded_trace_strength: 0.5     # a card they would recall less than half the time has "faded"
question_mix_round_start: {recall: 0.7, help: 0.3}            # before flipping: "What was under B 2?"
question_mix_stuck: {localise: 0.65, recall: 0.35}            # "I saw the other apple somewhere..."
question_mix_unsure: {localise: 0.4, identify: 0.3, help: 0.3}  # no idea where the partner is
answer_accuracy: 0.95         # yes/no to a confirmation is nearly always right

# --- stress and excitement (latent, 0..1) -----------------------------------------------------
initial_stress: 0.05
stress_gain_mismatch: 0.4     # a miss from calm touches the threshold for a moment, two in a row hold it; a long run levels off near 0.58
stress_gain_false_recall: 0.2 # being sure of a card and wrong is worse: one such miss crosses the threshold
stress_decay_per_s: 0.06      # half-life about 12 s, about one round: stress responses are phasic
stress_gain_idle_per_s: 0.04  # confusion in a long idle spell pulls stress towards 0.04 / (0.04 + 0.06) = 0.4, with a 10 s time constant
stress_gain_unanswered: 0.1   # a question left unanswered is mildly stressful
stress_relief_match: 0.4      # finding a pair takes much of the stress away
excitement_gain_match: 0.7
excitement_decay_per_s: 0.07  # half-life about 10 s: the joy of a match is brief
stress_threshold: 0.37        # 45 * 0.37^2 = 6 bpm: just above the paper's 5 bpm arousal threshold (felt arousal is ONE axis:
                              # high when (stress/0.37)^2 + (excitement/0.49)^2 > 1, i.e. when together they drive > ~6 bpm)
excitement_threshold: 0.49    # 25 * 0.49^2 = 6 bpm likewise; excitement stays above it for about 5 s after a match

# Hidden preference: fraction of stress each robot behaviour family takes away.
relief:
  instruct: 0.6    ## the preference the online learner should discover
  help: 0.05
  encourage: 0.05
