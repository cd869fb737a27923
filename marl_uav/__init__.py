"""marl-uav: multi-agent RL for UAV-assisted, AoI-sensitive IoT data forwarding.

Reproduces and extends arXiv 2502.09038 (Lang et al., "AoI-Sensitive Data Forwarding
with Distributed Beamforming in UAV-Assisted IoT").
"""

__version__ = "0.1.0"
