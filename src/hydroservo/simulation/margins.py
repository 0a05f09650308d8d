"""The loop margins of a design on a machine, with the following error at a contour's
feed: :func:`margins` (``hydroservo.margins``).

The analysis is the model's (:mod:`hydroservo.model.stability`); the contour is read here,
where contours may be loaded, and only when a following error is first asked for.
"""

from __future__ import annotations

from functools import partial
from pathlib import Path

from hydroservo.model.design import Design
from hydroservo.model.machine import Machine
from hydroservo.model.stability.margins import StabilityRequirement
from hydroservo.model.stability.operating import OperatingPoint, constraint_points
from hydroservo.model.stability.result import MarginsResult, margins_at_feed
from hydroservo.motion.contour import Contour
from hydroservo.motion.loaders import load_contour

__all__ = ["constraint_margins", "margins", "contour_feed"]


def contour_feed(contour: Contour | str | Path | None = None) -> float:
    """The feed of a contour, in/s: its fastest feed move (rapids excluded).

    Parameters
    ----------
    contour : Contour, name or path, optional
        A loaded contour, a shipped name or a file (default: the paper's, 24 in/min).

    Returns
    -------
    float
    """
    if not hasattr(contour, "segments"):
        contour = load_contour("paper" if contour is None else contour)
    return contour.feed_in_per_s


def margins(
    design: Design | str | Path | dict,
    machine: Machine | str | Path = "paper",
    spring: bool = False,
    *,
    requirement: StabilityRequirement | None = None,
    compare: bool = False,
    contour: Contour | str | Path | None = None,
    operating: OperatingPoint | None = None,
) -> MarginsResult:
    """Margins of each axis (one entry when both axes are the same machine).

    Parameters
    ----------
    design : Design, mapping, name or path
        As for :func:`hydroservo.evaluate` (``"A"``, a TOML file, a dict).
    machine : Machine, name or path
        Default: the paper's.
    spring : bool
        Make the shaft-spring variant the primary one (the sequence and
        ``meets_requirement``); default the rigid shaft, as the optimizers' constraint.
    requirement : StabilityRequirement, optional
        Minimum margins (default 6 dB and 45 deg).
    compare : bool
        Also compute the other variant (``result.rigid`` and ``result.spring``); on a
        ball-screw machine the rigid-screw comparison (``result.rigid_screw``).
    contour : Contour, name or path, optional
        Whose feed the following error is taken at (default: the paper's, 24 in/min);
        read only when the following error is first asked for.
    operating : OperatingPoint, optional
        Where a cylinder axis is linearised: the piston's position (a fraction of the
        stroke, or a length from the retracted end) and the direction of a slow move
        (default mid-stroke, extending; stated in the result: ``operating_points()``).

    Returns
    -------
    MarginsResult
        The margins now; the closed-loop figures (:meth:`MarginsResult.closed_loop`) and
        following errors when first asked for (``to_dict`` asks for all).

    Raises
    ------
    InputError
        A bad design or machine, or an analysis that fails numerically for an axis (see
        :func:`~hydroservo.model.stability.margins.axis_margins`).

    Examples
    --------
    >>> import hydroservo as hs
    >>> result = hs.margins("A")
    >>> result.meets_requirement
    True
    >>> round(result.closed_loop("x", "position").kv, 2)
    31.37
    """
    return margins_at_feed(
        design,
        machine,
        spring,
        requirement=requirement,
        compare=compare,
        feed=partial(contour_feed, contour),
        operating=operating,
    )


def constraint_margins(design, machine: Machine) -> list[MarginsResult]:
    """The margins the optimizers' stability constraint holds a design to: the one
    linearisation's, or on a cylinder those at each of its
    :func:`~hydroservo.model.stability.operating.constraint_points` (the stroke's ends,
    middle and softest position, each direction); the constraint is met where all are.

    Parameters
    ----------
    design : Design, DriveDesign or mapping
        As for :func:`margins`.
    machine : Machine

    Returns
    -------
    list of MarginsResult
    """
    return [margins(design, machine, operating=p) for p in constraint_points(machine)]
