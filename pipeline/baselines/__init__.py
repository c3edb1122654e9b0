"""Model-based baseline controllers on the same plant and interface as the SAC policies.

Importing this package registers the controller-file kinds ``static_gain`` and ``linear_state_space``.
Designs: :mod:`.static_gain` (optimal static output feedback on the SAC observations), :mod:`.damper`
(classical integrated-acceleration damper), :mod:`.lqg` (H2/LQG on a balanced-truncated model). The stage
``python -m pipeline.baselines`` designs, checks and compares them.
"""

from pipeline.sim.controllers import LinearStateSpaceController, StaticGainController

__all__ = ["LinearStateSpaceController", "StaticGainController"]
