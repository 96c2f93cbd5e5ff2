"""Robot models: every robot source behind one interface (:mod:`flnn_sym.model.base`)."""

from .base import JOINT_TYPES, ModelError, ModelFunctions, RobotModel, model_functions_from

__all__ = ["JOINT_TYPES", "ModelError", "ModelFunctions", "RobotModel", "model_functions_from"]
