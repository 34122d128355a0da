"""The graph tests' tooling (graph_fuzz.py: generated input and its injector) is imported
from here; it installs nothing users run.
"""
from pathlib import Path
import sys

if str(Path(__file__).parent) not in sys.path:
    sys.path.insert(0, str(Path(__file__).parent))
