"""Identification of MR damper models from measured data.

* :mod:`~semiactive.identification.data`: loaders of measured records (Dyke CSV in cm,
  plain CSV in SI), saturation detection;
* :mod:`~semiactive.identification.models`: identifiable models, bounds, extensions;
* :mod:`~semiactive.identification.fit`: differential-evolution identification;
* :mod:`~semiactive.identification.validate`: error measures and figures.
"""

from semiactive.identification.data import DamperRecord, detect_saturation, load_record, make_record
from semiactive.identification.fit import FitResult, FitSettings, identify
from semiactive.identification.models import MODELS, get_model, load_model
from semiactive.identification.validate import ValidationResult, validate

__all__ = [
    "DamperRecord",
    "FitResult",
    "FitSettings",
    "MODELS",
    "ValidationResult",
    "detect_saturation",
    "get_model",
    "identify",
    "load_model",
    "load_record",
    "make_record",
    "validate",
]
