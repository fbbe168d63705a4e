"""Fabrication: templates, parts (panels with hooks and knuckles, pins), assemblies."""
