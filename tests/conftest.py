import sys
from pathlib import Path

# test helpers (synthetic campaigns, builders) live beside the tests
sys.path.insert(0, str(Path(__file__).parent))


def pytest_sessionfinish(session, exitstatus):
    mod = sys.modules.get("synth_campaigns")
    if mod is not None:
        mod.cleanup()
