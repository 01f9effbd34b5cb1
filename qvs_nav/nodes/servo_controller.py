"""The servo_controller node: the qualitative visual-servoing law; publishes cmd_vel and a status."""
import sys

from .placeholder import run_placeholder


def main(argv=None) -> int:
    return run_placeholder("servo_controller", "the qualitative visual-servoing law; publishes cmd_vel and a status", argv)


if __name__ == "__main__":
    sys.exit(main())
