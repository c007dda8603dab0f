"""``python -m lsmstudy.cli``: the command line."""

from lsmstudy.cli import main

main()
