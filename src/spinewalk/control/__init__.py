"""Step-to-step feedback control of the walker and its Gymnasium environment."""
