"""What a harvester is made of and how it is driven: materials, the arm, patch, damping and excitation specs, the
frame, rotor and circuit specs, the named presets and a user's TOML file. Imports nothing else of ``harvest``."""
