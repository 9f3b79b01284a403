"""Studies of the model: signal analysis (:mod:`.analysis`), nonlinear against linear
(:mod:`.compare`), work–precision and stability charts (:mod:`.charts`) and figures
(:mod:`.plots`, the only module that imports matplotlib)."""
from .charts import stability_map, work_precision

__all__ = ["stability_map", "work_precision"]
