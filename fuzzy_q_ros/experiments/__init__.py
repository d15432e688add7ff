"""Layer 5, experiments on the navigation task: one in-process trial and the expansion of a sweep specification
into trials (:mod:`.trial`), and the Stable-Baselines3 peers on the same task (:mod:`.peers`) with their
hyper-parameters (:mod:`.peer_settings`)."""
