"""The version, in this one place: ``reissner_audio.__version__``, ``reissner-audio
--version`` and the package metadata (pyproject.toml: ``dynamic = ["version"]``) read it."""
__version__ = "0.1.0"
