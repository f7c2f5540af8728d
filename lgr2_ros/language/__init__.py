"""The language stage: instruction -> motion description -> reward-coder program -> RewardParams -> r_phi.

The model (or the offline ``rules`` backend) only ever writes text. That text is parsed by
``parser`` (``ast``, never executed), interpreted against the task's whitelisted call API
(``api``), and validated against the workspace (``params``) before it can become a reward.
"""

from lgr2_ros.language.errors import (
    BackendError,
    InstructionError,
    ParseError,
    TranslationError,
    ValidationError,
)
from lgr2_ros.language.params import RewardParams
from lgr2_ros.language.reward import RewardFunction
from lgr2_ros.language.translator import translate, translate_program

__all__ = [
    "BackendError",
    "InstructionError",
    "ParseError",
    "RewardFunction",
    "RewardParams",
    "TranslationError",
    "ValidationError",
    "translate",
    "translate_program",
]
