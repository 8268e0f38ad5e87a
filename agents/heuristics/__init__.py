"""Scripted bots, one module per arena, all sharing the skill-level scheme of ``base``."""
