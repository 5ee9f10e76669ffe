"""The electromechanically coupled harvester: one coupled system and its solves with their energy balance, the piezo
coupling both beam models share, the arm's model, solvers and response at motor speeds (``arm_*``), the frame's
coupled part (``frame_coupled``), the optimal load, and the one power-table builder behind the lookup the
navigation env consumes."""
