"""The path_planner node: plans the image path between two views (service plan_path, nav_msgs/srv/GetPlan)."""
import sys

from .placeholder import run_placeholder


def main(argv=None) -> int:
    return run_placeholder("path_planner", "plans the image path between two views (service plan_path, nav_msgs/srv/GetPlan)", argv)


if __name__ == "__main__":
    sys.exit(main())
