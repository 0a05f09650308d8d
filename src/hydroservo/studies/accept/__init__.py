"""Accept a machine by its measured circular tests (ISO 230-4): the figures and diagnoses
judged against a tolerance file, the ranked fault contributions, trends against earlier
reports, and the report (accept.json, report.html, report.pdf).

``accept(paths, conditions=..., tolerances=...)`` (:mod:`.result`) returns an
:class:`Acceptance`; ``load_conditions`` and ``load_tolerances`` read the TOML files.
"""

from hydroservo.studies.accept.conditions import TestConditions, load_conditions
from hydroservo.studies.accept.result import Acceptance, AcceptedTest, accept
from hydroservo.studies.accept.tolerances import Tolerances, load_tolerances

__all__ = [
    "Acceptance",
    "AcceptedTest",
    "TestConditions",
    "Tolerances",
    "accept",
    "load_conditions",
    "load_tolerances",
]
