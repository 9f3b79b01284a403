"""Presets: TOML scenes with a versioned schema in SI units (:mod:`.loader`)."""
from .loader import apply_overrides, find_preset, list_presets, load_preset, parse_override, preset_dirs, scene_from_dict

__all__ = ["apply_overrides", "find_preset", "list_presets", "load_preset", "parse_override", "preset_dirs", "scene_from_dict"]
