"""``python -m hydroservo.cli``."""

from hydroservo.cli import main

main()
