"""adaptive_pendulum: Nordgren & Meckl (1993), a neural-network vs. a model-based adaptive controller, as a ROS 2
lab."""

from pathlib import Path

__version__ = "0.1.0"

#: config/ of a source checkout (an installed package finds its files under <prefix>/share/adaptive_pendulum/).
SOURCE_CONFIG = Path(__file__).resolve().parent.parent / "config"
