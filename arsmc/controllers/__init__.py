"""Controllers, one module each, registered by name.

- ``arsmc``: the paper's adaptive robust sliding-mode law (:mod:`.arsmc_law`).
- ``compared``: the paper's compared method, Table 1 (:mod:`.compared`).
- ``slotine-li``: the classic adaptive law (:mod:`.slotine_li`).
- ``computed-torque``, ``pd-gravity``, ``none``: baselines (:mod:`.model_based`).
"""

from .arsmc_law import ArsmcController
from .base import Controller, StateLayout
from .compared import ComparedController
from .gains import default_gains
from .model_based import ComputedTorque, PassiveController, PdGravity, scaled_model
from .slotine_li import SlotineLiController

CONTROLLERS: dict[str, type[Controller]] = {
    cls.name: cls
    for cls in (
        ArsmcController,
        ComparedController,
        SlotineLiController,
        ComputedTorque,
        PdGravity,
        PassiveController,
    )
}
"""Every controller by its registry name."""

ADAPTIVE = ("arsmc", "compared", "slotine-li")
"""The regressor-based laws, whose θ̂ lives in a parameter basis."""

__all__ = [
    "ADAPTIVE",
    "CONTROLLERS",
    "ArsmcController",
    "ComparedController",
    "ComputedTorque",
    "Controller",
    "PassiveController",
    "PdGravity",
    "SlotineLiController",
    "StateLayout",
    "default_gains",
    "scaled_model",
]
