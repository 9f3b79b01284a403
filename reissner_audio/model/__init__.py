"""The physical model: SE(3) algebra (:mod:`.lie`), the beam (:mod:`.beam`), spatial loads
(:mod:`.loads`), the shared spatial discretisation (:mod:`._discrete`) and the linearised
model (:mod:`.linear`). docs/theory.md §1–§5, §7. Imports nothing above itself."""
