"""The audio path around the beam: excitations (:mod:`.excitation`), pickups
(:mod:`.pickup`), the decimator (:mod:`.decimate`) and sound files (:mod:`.wav_io`), with
their numba kernels. docs/theory.md §8. Imports only :mod:`reissner_audio.model`."""
