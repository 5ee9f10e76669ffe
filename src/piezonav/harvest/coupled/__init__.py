"""The electromechanically coupled harvester: coupling Θ and capacitance C_p, the assembled model, the harmonic
solve with its energy balance, the response at motor speeds, the frame's tone-by-tone response and power table,
the optimal load, and the power-vs-RPM lookup the navigation env consumes."""
