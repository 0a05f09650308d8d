"""``python -m hydroservo.cli``."""

from hydroservo.cli import main

if __name__ == "__main__":  # importing the module (the docs' API reference) runs nothing
    main()
