"""The rendered simulator: scenes as data, a homography renderer, robot kinematics, ground
truth."""
