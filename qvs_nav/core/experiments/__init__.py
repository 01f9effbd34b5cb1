"""The paper's experiments (section 3) in closed loop on the simulator."""
