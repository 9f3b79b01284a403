"""What a :class:`~reissner_audio.engine.synth.Synth` runs, planned before anything is
allocated: the scene (planned, or turned into its plane), the scheme and its K (the
amplitude pilot's for a step-filtered scheme, docs/theory.md §15.6).

:meth:`Synth.plan` keeps it, so an :class:`~reissner_audio.Instrument` learns a velocity
class's scheme and K without preparing a synth it would drop (docs/instrument.md, "K per
velocity"), and the synth's own ``prepare`` does not plan again.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from ..schemes import FILTERED_SCHEMES, PLANAR_TWINS, get_scheme
from .scene import Scene


@dataclasses.dataclass(frozen=True)
class RunPlan:
    """A synth's run, planned.

    Attributes
    ----------
    scene : Scene
        The scene that runs (planned, or turned into its plane).
    rotation : ndarray (3, 3) or None
        The running scene is the user's turned about x by it.
    scheme_name : str
        The scheme that steps it.
    oversample : int
        Steps per output frame (K).
    dt_s : float
        The step (s).
    filter_peak : float or None
        A step-filtered scheme's lower filter peak (docs/theory.md §15.14), None the shipped.
    """

    scene: Scene
    rotation: np.ndarray | None
    scheme_name: str
    oversample: int
    dt_s: float
    filter_peak: float | None = None


def plan_run(user_scene: Scene, fs: float, nonlinear_defaults, switching: bool, pilot_gain: float,
             min_oversample: int, lower_peak: bool = False) -> RunPlan:  # fmt: skip
    """The run of a synth of ``user_scene`` at ``fs`` (Hz) with the synth's settings
    (:class:`~reissner_audio.engine.synth.Synth`: ``nonlinear_defaults``, ``pilot_gain``,
    ``min_oversample``, ``lower_peak``; ``switching``: an ``"auto"`` run plans on the
    schemes it can hand to its linear model)."""
    from .pilot import piloted_step
    from .planner import nonlinear_choice, plan, planar_frame
    from .tuning import louder_scene  # (lazily, as the planner: not on the import path)

    scene = user_scene
    if fs != scene.render.sample_rate_hz:
        scene = dataclasses.replace(scene, render=dataclasses.replace(scene.render, sample_rate_hz=fs))  # validates fs
    rotation, as_3d = None, None
    if scene.render.model == "auto":
        from .voice import LEAPFROG_SCHEMES, MODAL_SCHEMES

        # a switching run plans on the schemes it can hand to its linear model (as an instrument's voice)
        schemes = nonlinear_defaults or (LEAPFROG_SCHEMES + MODAL_SCHEMES if switching else None)
        planned = plan(scene, scene.render.tolerance_cents, schemes=schemes)
        scene, rotation = planned.scene, planned.rotation
    else:
        free = scene.render.model == "nonlinear" and scene.render.scheme is None
        pick = nonlinear_choice(louder_scene(scene, pilot_gain), nonlinear_defaults) if free else None
        frame = planar_frame(scene, pick=pick) if pick is not None and pick[0] in PLANAR_TWINS else None
        if frame is not None:  # planar until a live event leaves the plane
            scene, rotation = frame
            as_3d = dataclasses.replace(scene, render=dataclasses.replace(scene.render, scheme=PLANAR_TWINS[pick[0]]))
        elif pick is not None and pick[0] == "lgvi-filtered":  # cheaper, within the tolerance
            beta = scene.render.filter_beta if pick[2] is None else pick[2]  # β planned on this mesh (§15.7)
            render = dataclasses.replace(scene.render, scheme=pick[0], oversample=pick[1], filter_beta=beta)
            scene = dataclasses.replace(scene, render=render)
    # a planar run takes the 3D scheme's step: the same signal, and it may move into 3D
    oversample, dt_s = (as_3d if as_3d is not None else scene).oversampling()
    name = get_scheme(scene.render.scheme_name).name
    peak = {}
    if name in FILTERED_SCHEMES:  # substeps where the amplitude needs them (§15.6; a lower peak, §15.14)
        k = max(oversample, min_oversample)
        oversample, peak = piloted_step(louder_scene(scene, pilot_gain), k, fs, scene.render.filter_beta_value, name,
                                        scene.render.oversample == "auto",  # a given K is kept (§15.12)
                                        min_oversample if lower_peak else 0)  # fmt: skip
        dt_s = 1.0 / (oversample * fs)
    return RunPlan(scene, rotation, name, int(oversample), float(dt_s), peak.get("filter_peak"))
