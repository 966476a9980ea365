"""Video and snapshots of recorded runs: the bag replayed in the MuJoCo model, offscreen (payload_walk render)."""
