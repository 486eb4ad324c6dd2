"""Bed pose and bed events from four load cells.

Pipeline: raw counts -> `calibration` (tare, gain, auto re-tare, drift) -> kg per leg ->
`features` over sliding `windows` -> a classifier (`bayes` or `fuzzy`, wrapped in `model`, saved as
JSON) -> `temporal` (an HMM over pose transitions) -> `tracker` (events for the coordinator;
`onset` sees a sit-up start while the person still moves).
Offline: `dataset` reads the pose CSV contract, `table` enrols each person and builds the
feature table, `evaluate` runs leave-one-subject-out CV beside the naive CoP baseline, `cli` is
`nightstand pose train|evaluate`, `recorder` writes live board samples to CSV for labelling,
`pressure_map` turns PMD pressure maps into the four corner loads a bed would see, `atomic`
writes files whole or not at all.

Pose labels (the paper's five plus out of bed):
- `lying`          lying flat: supine or on either side ("lying")
- `reclining`      lying against the raised head section of the bed, 45-60 deg ("reclining")
- `sitting_up`     sitting upright in bed, both legs stretched out ("sitting up")
- `sitting_leg_up` sitting upright in bed with one knee drawn up ("sitting with one leg up")
- `sitting`        sitting on the side edge, feet on the floor, the pre-exit pose ("sitting")
- `out_of_bed`     nobody on the bed

Any other label in a recording (`transition`, or a caregiver's own such as `kneeling`) is kept as a
class of its own: it is trained and scored like the poses, `nightstand pose` names it on stderr,
and `--exclude LABEL` leaves it out.  The tracker's events only look at the labels above, so an
extra class never raises `sat_up` or `lay_down`.
"""

# The five in-bed poses of the must-show (the paper's five, in our words).
POSES = ("lying", "reclining", "sitting_up", "sitting_leg_up", "sitting")

# What the mission needs to know: it never needs one leg up from two.
MISSION_CLASS = {
    "lying": "lying",
    "reclining": "reclining",
    "sitting_up": "upright",
    "sitting_leg_up": "upright",
    "sitting": "on_the_edge",
    "out_of_bed": "out_of_bed",
}
MISSION_CLASSES = ("lying", "reclining", "upright", "on_the_edge", "out_of_bed")

RECUMBENT = ("lying", "reclining")
UPRIGHT = ("sitting_up", "sitting_leg_up", "sitting")
OUT = "out_of_bed"
