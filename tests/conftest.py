"""Shared by every layer: tests/ on sys.path for the helper modules that live here (scn_fakes)."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
