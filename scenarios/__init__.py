"""Scenario files (TOML) and their language: schema, binding and checks against the FMUs."""

from pathlib import Path

SHIPPED_DIR = Path(__file__).resolve().parent  # the shipped scenario files and reference/
