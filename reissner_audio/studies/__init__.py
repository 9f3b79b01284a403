"""Studies of the model: signal analysis (:mod:`.analysis`), nonlinear against linear
(:mod:`.compare`), the work–precision study (:mod:`.work_precision`), the stability map
(:mod:`.stability`), the partials both measure (:mod:`.partials`) and figures
(:mod:`.plots`, the only module that imports matplotlib)."""
from .stability import stability_map
from .work_precision import work_precision

__all__ = ["stability_map", "work_precision"]
