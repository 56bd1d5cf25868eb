"""The Shadow Modular Grasper over LCM: message translators, safety guards, programs."""
