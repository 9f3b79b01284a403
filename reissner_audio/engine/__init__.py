"""What runs a scene: the validated :class:`~.scene.Scene`, the plugin-style
:class:`~.synth.Synth`, the offline :func:`~.renderer.render`, the :mod:`.planner` and
block timing. Built on ``model``, ``audio`` and ``schemes``."""
