"""The robot model: Delta geometry and its numeric and CasADi kinematics."""
