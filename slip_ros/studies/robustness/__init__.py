"""The Monte Carlo robustness study (``slip-ros robustness``): how long each touchdown
policy keeps the hopper running on random terrain, under pushes and with noise.

settings: what it runs and reports; study: the vectorised runner; parallel: over
processes; outputs and plot: table, CSV, JSON and figure; faces: how often the deadbeat
schedule's foot meets a step's face against a fixed angle of its gait.  The policies are
planning.policies', the terrain model.terrain's.
"""

from ...model.terrain import BlockTerrains, touchdown_blocks
from ...planning.foothold import ANGLE_LIMIT, FOOT_MARGIN, LOOKAHEAD
from ...planning.policies import (
    DEADBEAT_HEIGHT,
    DEADBEAT_SPEED,
    FAULT_NO_ANGLE,
    FAULT_OUTSIDE_DESIGN,
    FAULT_OUTSIDE_TABLE,
    POLICIES,
    RAIBERT_GAIN,
    RETRACTION_APEX,
    RETRACTION_GAIN,
    RETRACTION_RATE,
    TablePolicies,
    retraction_angle,
    retraction_touchdown,
)
from .faces import face_hits, face_rates
from .outputs import CSV_COLUMNS, format_table, settings_dict, study_json, write_csv, write_outputs
from .parallel import run_parallel
from .plot import plot_survival
from .settings import (
    DEFAULT_AMPLITUDES,
    DEFAULT_BLOCK_LENGTH,
    DEFAULT_NOISE,
    DEFAULT_PUSHES,
    FAULT_LABELS,
    FAULT_STEP_FACE,
    LEVELS_AHEAD,
    NOISE_UNIT,
    PUSH_RATE,
    TERRAINS,
    VARIANTS,
    Row,
    StudySettings,
    disturbance,
)
from .study import Study, run_study

__all__ = [
    "POLICIES",
    "VARIANTS",
    "StudySettings",
    "Row",
    "Study",
    "run_study",
    "run_parallel",
    "face_rates",
    "face_hits",
    "write_outputs",
    "plot_survival",
    "format_table",
    "study_json",
    "settings_dict",
    "write_csv",
    "disturbance",
    "NOISE_UNIT",
    "PUSH_RATE",
    "RAIBERT_GAIN",
    "FOOT_MARGIN",
    "LOOKAHEAD",
    "DEFAULT_AMPLITUDES",
    "DEFAULT_PUSHES",
    "DEFAULT_NOISE",
    "DEFAULT_BLOCK_LENGTH",
    "FAULT_OUTSIDE_TABLE",
    "FAULT_NO_ANGLE",
    "FAULT_OUTSIDE_DESIGN",
    "FAULT_STEP_FACE",
    "FAULT_LABELS",
    "ANGLE_LIMIT",
    "CSV_COLUMNS",
    "TERRAINS",
    "LEVELS_AHEAD",
    "RETRACTION_RATE",
    "RETRACTION_APEX",
    "RETRACTION_GAIN",
    "DEADBEAT_SPEED",
    "DEADBEAT_HEIGHT",
    "BlockTerrains",
    "touchdown_blocks",
    "TablePolicies",
    "retraction_angle",
    "retraction_touchdown",
]
