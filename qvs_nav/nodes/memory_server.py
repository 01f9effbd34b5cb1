"""The memory_server node: loads a visual memory and serves localization, images and features."""
import sys

from .placeholder import run_placeholder


def main(argv=None) -> int:
    return run_placeholder("memory_server", "loads a visual memory and serves localization, images and features", argv)


if __name__ == "__main__":
    sys.exit(main())
