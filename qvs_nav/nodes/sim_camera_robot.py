"""The sim_camera_robot node: renders the simulated camera and integrates cmd_vel with the robot kinematics."""
import sys

from .placeholder import run_placeholder


def main(argv=None) -> int:
    return run_placeholder("sim_camera_robot", "renders the simulated camera and integrates cmd_vel with the robot kinematics", argv)


if __name__ == "__main__":
    sys.exit(main())
