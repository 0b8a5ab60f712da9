"""Fixed locations inside the repository (the tooling writes nowhere else)."""
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
SRC = REPO / "src"
VENV = REPO / ".venv"
VENV_PYTHON = VENV / "bin" / "python"
BUILD = REPO / "build"
RUNS = REPO / "runs"
REQUIREMENTS = REPO / "requirements.txt"
DDS_PROFILE = REPO / "config" / "dds" / "fastdds_loopback.xml"
SCENARIOS = REPO / "scenarios"
DEFAULT_SCENARIO = SCENARIOS / "default.yaml"
FIELD_TEST_SCENARIO = SCENARIOS / "lane_closure_field_test.yaml"
MSG_PACKAGE = SRC / "rsb_msgs"
PYTHON_PACKAGES = ("rsb_common", "rsb_sim", "rsb_barrel", "rsb_lead", "rsb_experiments")


def in_venv() -> bool:
    """True when this interpreter is the workspace venv's."""
    import sys
    return Path(sys.prefix).resolve() == VENV.resolve()
