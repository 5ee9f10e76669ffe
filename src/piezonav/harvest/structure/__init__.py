"""The mechanics without the piezoelectric coupling: beam elements (Euler-Bernoulli, Timoshenko), the composite
section, the arm's mesh and the four-arm frame's assembly, modes, and the closed-form cantilever references."""
