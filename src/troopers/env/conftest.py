"""pytest: skip this package's doctests where the ``rl`` extra (gymnasium, pettingzoo) is missing."""

from importlib.util import find_spec

collect_ignore_glob = [] if find_spec("gymnasium") and find_spec("pettingzoo") else ["*.py"]
