"""``python -m ehservo.cli`` runs the ``ehservo`` command line."""

from . import main

main(prog_name="ehservo")
