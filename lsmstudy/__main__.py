"""``python -m lsmstudy``: the command line, as the ``lsmstudy`` script."""

from lsmstudy.cli import main

main()
