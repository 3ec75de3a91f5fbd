"""A planner module that parses its options as it is imported and refuses what it finds."""

import argparse

OPTIONS = argparse.ArgumentParser(prog="my_planner").parse_args(["--graspeval-flag"])
