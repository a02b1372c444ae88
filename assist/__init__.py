"""The assistance system: target speed from SPaT (Eq. 4), scenario trees, the MPC family
(Eq. 3, Eq. 7) and the rule-based GLOSA baseline."""
