"""The tracker node: KLT tracking and point transfer (eqs. 1-4, 21) on each camera image."""
import sys

from .placeholder import run_placeholder


def main(argv=None) -> int:
    return run_placeholder("tracker", "KLT tracking and point transfer (eqs. 1-4, 21) on each camera image", argv)


if __name__ == "__main__":
    sys.exit(main())
