"""``reissner-audio validate``: checks that a scene renders as the plugin contract promises
(:mod:`.checks`)."""
