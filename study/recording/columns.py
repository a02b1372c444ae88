"""The columns of a run's tables and what they mean, written once (docs/recording.md §3).

The step log's and the events' descriptions are the dataset's data dictionaries,
``task-ecodrive_beh.json`` and ``task-ecodrive_events.json`` at the root
(:mod:`study.recording.dataset`).
"""

BEH_COLUMNS = (
    "onset_s", "block", "condition", "step", "position_m", "speed_mps", "advised_control_mps2",
    "applied_control_mps2", "error_mps2", "error_bin", "target_speed_mps", "fuel_ml", "advised_speed_mps",
    "next_light", "light_phase", "light_countdown_s", "gap_m", "solve_ms", "late_solve",
    "advised_band_low_mps", "advised_band_high_mps", "preview_s", "cue", "residual_mps2", "saturated",
    "driver_model", "cap_bound", "excitation_mps",
)
"""The step log's columns. ``advised_speed_mps`` is the marker the HUD showed at the step's
start (the followable preview ``preview_s`` ahead, or the legacy speed after one step,
Eq. 1), ``advised_band_*`` its band (n/a for legacy advice) and ``cue`` the cue of the
step's first frame. ``error_mps2`` is u^f - u against the step's advice u(k);
``residual_mps2`` the residual against the driver's identified response (the error for
legacy advice) and ``error_bin`` its bin in the learner's bins then in use; ``saturated``
whether it lies outside them; ``driver_model`` the model (``population`` or ``personal``)
planning when the step began (both gate counts, docs/design.md §11.2-§11.5, §11.9); ``cap_bound``
whether the safety cap lowered the plan's advice u(k) (docs/design.md §8); ``excitation_mps``
the known signal in the marker at the step's start (0 where none, docs/design.md §11.8)."""
BEH_COLUMN_DESCRIPTIONS = {
    "onset_s": {"Description": "time of the step's start since the block's start", "Units": "s"},
    "block": {"Description": "the protocol's block (one run per block)"},
    "condition": {"Description": "the block's advice condition",
                  "Levels": {"none": "no advice", "passive": "advice that ignores the driver's errors",
                             "personalised": "SMPC with the participant's chain, learnt during the session",
                             "paper-smpc": "SMPC with the paper's chain"}},
    "step": {"Description": "control step, from 0"},
    "position_m": {"Description": "the car's position along the road at the step's start", "Units": "m"},
    "speed_mps": {"Description": "the car's speed at the step's start", "Units": "m/s"},
    "advised_control_mps2": {"Description": "the advised control u(k) (n/a without advice)", "Units": "m/s^2"},
    "applied_control_mps2": {"Description": "the participant's mean applied control u^f over the step",
                             "Units": "m/s^2"},
    "error_mps2": {"Description": "applied minus advised control, u^f - u(k)", "Units": "m/s^2"},
    "error_bin": {"Description": "bin of the residual in the learner's bins then in use (from 0)"},
    "target_speed_mps": {"Description": "the plan's Eq. 4 target: the speed that reaches, in a green window, the "
                                        "light the plan works towards (the next, or past a green it is about to "
                                        "cross), judged with the planner's settings", "Units": "m/s"},
    "fuel_ml": {"Description": "fuel used during the step", "Units": "mL"},
    "advised_speed_mps": {"Description": "the advised speed the HUD showed at the step's start", "Units": "m/s"},
    "next_light": {"Description": "number of the next traffic light, from 1 (0: none ahead)"},
    "light_phase": {"Description": "the next light's phase at the step's start",
                    "Levels": {"red": "red", "green": "green", "none": "no light ahead"}},
    "light_countdown_s": {"Description": "time until the next light changes phase", "Units": "s"},
    "gap_m": {"Description": "gap to the car ahead (n/a without one)", "Units": "m"},
    "solve_ms": {"Description": "time the planner took for the step's advice (n/a if late)", "Units": "ms"},
    "late_solve": {"Description": "whether the advice came late and the shifted previous plan was used",
                   "Levels": {"0": "on time", "1": "late"}},
    "advised_band_low_mps": {"Description": "lower edge of the advised speed's band (n/a for legacy advice)",
                             "Units": "m/s"},
    "advised_band_high_mps": {"Description": "upper edge of the advised speed's band (n/a for legacy advice)",
                              "Units": "m/s"},
    "preview_s": {"Description": "how far ahead the advised speed looks (n/a for legacy advice)", "Units": "s"},
    "cue": {"Description": "the HUD's cue at the step's first frame (n/a without advice)",
            "Levels": {"accelerate": "accelerate", "hold": "hold the speed", "ease off": "lift off and coast",
                       "brake": "brake"}},
    "residual_mps2": {"Description": "applied control against the driver's identified response "
                                     "(the error for legacy advice)", "Units": "m/s^2"},
    "saturated": {"Description": "whether the residual lies outside the learner's bins",
                  "Levels": {"0": "inside", "1": "outside"}},
    "driver_model": {"Description": "the model planning when the step began (personal only while both of the "
                                    "gate's counts hold: held-out prediction and the block's fuel count)",
                     "Levels": {"population": "the population's model", "personal": "the participant's own"}},
    "cap_bound": {"Description": "whether the safety cap on the car ahead lowered the plan's advice (n/a without "
                                 "advice)", "Levels": {"0": "the plan's advice", "1": "lowered by the cap"}},
    "excitation_mps": {"Description": "the known signal added to the drawn marker at the step's start, for "
                                      "identification in closed loop (0 where none)", "Units": "m/s"},
}
"""The step log's column descriptions (its BIDS data dictionary, ``task-ecodrive_beh.json``
at the root, :mod:`study.recording.dataset`)."""
FRAME_COLUMNS = ("onset_s", "frame", "throttle", "brake", "applied_control_mps2", "speed_mps", "position_m",
                 "frame_ms", "paused")
EVENT_COLUMNS = ("onset", "duration", "trial_type", "detail")
EVENT_COLUMN_DESCRIPTIONS = {
    "onset": {"Description": "time of the event since the block's start", "Units": "s"},
    "duration": {"Description": "duration of the event (0: an instant)", "Units": "s"},
    "trial_type": {"Description": "what happened", "Levels": {
        "block_start": "the block started", "block_end": "the block ended (detail: its status)",
        "pause": "the participant paused", "resume": "the participant resumed",
        "device_lost": "the pedals' controller was disconnected", "device_returned": "it was reconnected",
        "late_solve": "the step's advice came late", "red_violation": "the car crossed a red light",
        "personal_model": "the learner's gate switched model", "quit": "the block was ended early",
        "aborted": "the run was closed by driverloop recover after a crash",
        "cap_bindings": "the block ended with steps whose advice the safety cap lowered (detail: how many)",
        "fuel_count": "before a personalised block, the gate's fuel count: won or lost, both models' predicted mpg",
        "fuel_models": "SUMO's fuel models could not score the block, which is scored by Eq. 2 alone (detail: why)"}},
    "detail": {"Description": "what the event concerns, in words"},
}
"""The events' column descriptions (``task-ecodrive_events.json`` at the root)."""
