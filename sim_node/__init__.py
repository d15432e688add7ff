"""The robot world on pybullet, its Gymnasium env and the simulator node.

Importing ``sim_node`` registers the Gymnasium env ``FuzzyQNav-v0`` (:class:`sim_node.env.FuzzyQNavEnv`) when
gymnasium is installed (the ``test`` and ``bench`` extras); pybullet is imported only when a world is built.
"""

import importlib.util

if importlib.util.find_spec("gymnasium") is not None:
    import gymnasium

    if "FuzzyQNav-v0" not in gymnasium.registry:
        gymnasium.register(id="FuzzyQNav-v0", entry_point="sim_node.env:FuzzyQNavEnv")
