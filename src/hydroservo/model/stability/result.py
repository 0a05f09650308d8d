"""The margins of every axis of a machine with a design: :class:`MarginsResult`, and
:func:`margins_at_feed` that computes it. The closed-loop figures and the following error
at the contour's feed are computed when first asked for; the feed itself is given by the
caller (:func:`hydroservo.margins` reads it from a contour: the model loads no contours)."""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hydroservo.errors import InputError
from hydroservo.io.files import json_ready
from hydroservo.io.units import MM_PER_IN
from hydroservo.model import contracts
from hydroservo.model.axes import CONTROLLERS, DriveDesign, as_drive_design
from hydroservo.model.design import Design, as_design
from hydroservo.model.machine import Machine, load_machine
from hydroservo.model.plants.ballscrew import BallScrew
from hydroservo.model.stability.bode import bode_plot
from hydroservo.model.stability.closed_loop import ClosedLoopFigures, closed_loop_figures
from hydroservo.model.stability.drive_linear import (
    drive_closed_loop,
    drive_margins,
    loop_names,
    rigid_screw_margins,
)
from hydroservo.model.stability.loops import LOOP_NAMES, loop_polynomials
from hydroservo.model.stability.margins import (
    AxisMargins,
    LoopMargins,
    StabilityRequirement,
    axis_margins,
)
from hydroservo.model.stability.operating import (
    OperatingPoint,
    is_cylinder,
    operating_arguments,
)

__all__ = ["MarginsResult", "margins_at_feed"]


def _axis_margins(
    design: Design, machine: Machine, spring: bool, operating: OperatingPoint | None = None
) -> tuple[AxisMargins, ...]:
    axes = (machine.x,) if _same_axes(machine, design) else machine.axes
    names = ("x", "y") if len(axes) == 2 else ("x",)
    out = []
    for name, axis in zip(names, axes):
        try:
            if machine.drive:  # the axis's own discrete linearisation (one model)
                controller = design.x if name == "x" else design.y
                point = operating_arguments(axis.plant, operating)
                out.append(drive_margins(axis.plant, controller, point))
                continue
            out.append(axis_margins(axis, design, spring))
        except InputError as exc:
            raise InputError(f"machine {machine.name} ({name} axis): {exc}") from None
    return tuple(out)


def _same_axes(machine: Machine, design) -> bool:
    """Whether both axes are the same (machine, and the controllers of a drive design)."""
    return machine.x == machine.y and (not machine.drive or design.x == design.y)


@dataclass(frozen=True)
class MarginsResult(Sequence):
    """Margins of the velocity and position loops of every axis, and the requirement.

    A sequence of :class:`AxisMargins` (one per axis; one entry when both axes are the
    same machine) of the ``primary`` variant, so ``StabilityRequirement.met(result)``
    reads it directly. The closed-loop figures of each loop (bandwidth, Kv, peaks, disk
    margins: :meth:`closed_loop`) and the following error at the contour's feed
    (:meth:`following_error_in`) are computed when first asked for (about 1 ms a loop;
    the margins alone, the optimizers' constraint, cost 3.5 ms here).

    Attributes
    ----------
    design : Design
        The design analysed: the servo's five parameters ``K1, T1, T2, K3, Lm``.
    machine_name : str
        The machine's name (``"paper"``, a file's stem).
    axis_names : tuple of str
        ``("x",)`` for a machine whose axes are the same, else ``("x", "y")``.
    rigid, spring : tuple of AxisMargins or None
        The rigid-shaft loops (the optimizers' constraint) and the shaft-spring variant,
        each None when not computed.
    requirement : StabilityRequirement
        What :attr:`meets_requirement` checks (default 6 dB and 45 deg).
    primary : {"rigid", "spring"}
        The variant the sequence holds.
    machine : Machine or None
        The machine analysed (None for a result read back from JSON).
    feed : float, callable or None
        The contour's feed, in/s (:attr:`feed_in_per_s`), or a function of no arguments
        that gives it when first asked for (:func:`hydroservo.margins` passes its
        contour's, so the contour is read only if a following error is asked for); None:
        no feed (a result read back from JSON keeps the one it was written with).
    loops : tuple of str
        The loops the axes' controller has: ``("velocity", "position")`` for the paper's
        servo and the cascade, ``("position",)`` for LinuxCNC's PID and the cylinder's
        P + feedforward (one loop, closed on the position). What the reports show; a
        one-loop controller's ``"velocity"`` entry is its one loop too.
    operating : OperatingPoint or None
        Where a cylinder axis is linearised (the piston's position and the direction;
        :mod:`~hydroservo.model.stability.operating`); None for the other axes.
    rigid_screw : tuple of AxisMargins or None
        A ball-screw machine's comparison (``compare=True``): the margins its axes would
        have were the screw rigid (:class:`~hydroservo.model.stability.drive_linear.
        RigidScrew`), beside its two-mass model's; None otherwise.
    """

    design: Design
    machine_name: str
    axis_names: tuple
    rigid: tuple | None
    spring: tuple | None
    requirement: StabilityRequirement = field(default_factory=StabilityRequirement)
    primary: str = "rigid"
    machine: Machine | None = field(default=None, repr=False, compare=False)
    feed: float | Callable[[], float] | None = field(default=None, repr=False, compare=False)
    loops: tuple = LOOP_NAMES
    operating: OperatingPoint | None = None
    rigid_screw: tuple | None = None

    @property
    def axes(self) -> tuple:
        """The AxisMargins of the primary variant."""
        return getattr(self, self.primary)

    def __iter__(self) -> Iterator[AxisMargins]:
        return iter(self.axes)

    def __len__(self) -> int:
        return len(self.axes)

    def __getitem__(self, i):
        return self.axes[i]

    @property
    def meets_requirement(self) -> bool:
        """Whether every loop of every axis (primary variant) meets the requirement."""
        return self.requirement.met(self.axes)

    def _axis_index(self, axis: str) -> int:
        if axis not in ("x", "y"):
            raise InputError(f"axis must be x or y, got {axis!r}")
        return self.axis_names.index(axis) if axis in self.axis_names else 0

    def _variant(self, variant: str | None) -> str:
        variant = variant or self.primary
        if variant not in ("rigid", "spring") or getattr(self, variant) is None:
            raise ValueError(f"this result has no {variant!r} variant")
        return variant

    def loop(self, axis: str, loop: str, variant: str | None = None) -> LoopMargins:
        """The gain and phase margins of one open loop of one axis.

        Parameters
        ----------
        axis : {"x", "y"}
            The axis (either, for a machine whose axes are the same).
        loop : {"velocity", "position"}
            The velocity loop (cut at the tachometer) or the position loop (cut at the
            position feedback, the velocity loop closed).
        variant : {"rigid", "spring"}, optional
            The rigid shaft or the shaft-spring variant (default: :attr:`primary`; the
            other is there only if it was computed, ``compare=True``).

        Returns
        -------
        LoopMargins
            Gain margin (dB), phase margin (deg), their crossovers (rad/s), the closed
            loop's stability and poles.

        Raises
        ------
        ValueError
            If the result has no such variant.

        Examples
        --------
        >>> import hydroservo as hs
        >>> position = hs.margins("A").loop("x", "position")
        >>> round(position.gain_margin_db, 1), round(position.phase_margin_deg, 1)
        (13.5, 68.4)
        """
        axes = getattr(self, self._variant(variant))
        return getattr(axes[self._axis_index(axis)], loop)

    @property
    def _cache(self) -> dict:
        """Figures computed so far (or read back by :meth:`from_dict`)."""
        if "_figures" not in self.__dict__:
            object.__setattr__(self, "_figures", {})
        return self.__dict__["_figures"]

    @property
    def feed_in_per_s(self) -> float:
        """The contour's feed, in/s: its fastest feed move (rapids excluded), as ``feed``
        gives it (asked for once)."""
        if "feed" not in self._cache:
            if self.feed is None:
                raise ValueError("this result has no feed (margins_at_feed(..., feed=...))")
            self._cache["feed"] = self.feed() if callable(self.feed) else self.feed
        return self._cache["feed"]

    def closed_loop(self, axis: str, loop: str, variant: str | None = None) -> ClosedLoopFigures:
        """What one loop of one axis does closed, T = L/(1+L).

        The figures servo engineers read beside the margins (see
        :func:`~hydroservo.model.stability.closed_loop.closed_loop_figures`), computed
        when first asked for (about 1 ms) and kept.

        Parameters
        ----------
        axis : {"x", "y"}
            The axis (either, for a machine whose axes are the same).
        loop : {"velocity", "position"}
            The velocity loop or the position loop (the velocity loop closed inside it).
        variant : {"rigid", "spring"}, optional
            The rigid shaft or the shaft-spring variant (default: :attr:`primary`).

        Returns
        -------
        ClosedLoopFigures
            Bandwidth (rad/s; ``bandwidth_hz`` in Hz), the static gain, the velocity error
            constant Kv (1/s), the resonance peaks and the disk margins (dB, deg).

        Raises
        ------
        InputError
            If ``axis`` or ``loop`` is not one of those named.
        ValueError
            If the result has no such variant, or no machine to analyse (a result read
            back by :meth:`from_dict` has only the figures it was written with).

        Examples
        --------
        >>> import hydroservo as hs
        >>> figures = hs.margins("A").closed_loop("x", "position")
        >>> round(figures.kv, 2), round(figures.bandwidth_hz, 1)
        (31.37, 7.8)
        """
        variant = self._variant(variant)
        if loop not in LOOP_NAMES:
            raise InputError(f"loop must be one of {', '.join(LOOP_NAMES)}, got {loop!r}")
        name = self.axis_names[self._axis_index(axis)]
        key = (variant, name, loop)
        if key not in self._cache:
            if self.machine is None:
                raise ValueError("this result has no machine to analyse (loaded from JSON)")
            axis_machine = self.machine.x if name == "x" else self.machine.y
            if self.machine.drive:
                controller = self.design.x if name == "x" else self.design.y
                stable = self.loop(name, loop, variant).closed_loop_stable
                self._cache[key] = drive_closed_loop(
                    axis_machine.plant,
                    controller,
                    loop,
                    stable,
                    operating_arguments(axis_machine.plant, self.operating),
                )
                return self._cache[key]
            num, den = loop_polynomials(axis_machine, self.design, variant == "spring")[
                LOOP_NAMES.index(loop)
            ]
            with np.errstate(all="ignore"):
                self._cache[key] = closed_loop_figures(
                    num, den, self.loop(name, loop, variant).closed_loop_stable
                )
        return self._cache[key]

    def following_error_in(self, axis: str, variant: str | None = None) -> float:
        """The steady following error of one axis moving alone at the contour's feed.

        The lag behind a ramp command at :attr:`feed_in_per_s` of the linear position
        loop (no friction or backlash): the feed over the loop's Kv.

        Parameters
        ----------
        axis : {"x", "y"}
            The axis (either, for a machine whose axes are the same).
        variant : {"rigid", "spring"}, optional
            The rigid shaft or the shaft-spring variant (default: :attr:`primary`).

        Returns
        -------
        float
            The following error, in (multiply by 1e3 for mils).

        Examples
        --------
        >>> import hydroservo as hs
        >>> round(1e3 * hs.margins("A").following_error_in("x"), 2)  # mils at 24 in/min
        12.75
        """
        return self.closed_loop(axis, "position", variant).following_error_in(self.feed_in_per_s)

    def __repr__(self) -> str:
        worst = min(
            (getattr(a, lp).phase_margin_deg for a in self.axes for lp in self.loops),
            default=math.nan,
        )
        return (
            f"MarginsResult(machine={self.machine_name!r}, axes={len(self)}, "
            f"{self.primary}, worst PM {worst:.2f} deg, meets "
            f"{self.requirement.gain_margin_db:g} dB / "
            f"{self.requirement.phase_margin_deg:g} deg: {self.meets_requirement})"
        )

    def to_dict(self) -> dict[str, Any]:
        """The whole result as plain values that :func:`json.dumps` accepts.

        Computes every closed-loop figure and following error not asked for yet (and so
        needs the feed). :meth:`from_dict` reads it back.

        Returns
        -------
        dict
            ``design``, ``machine`` (its name), ``requirement``
            (:meth:`StabilityRequirement.to_dict`), ``primary``, ``meets_requirement``,
            ``feed_in_per_s`` (in/s), ``axes_identical`` (both axes the same machine:
            ``y`` repeats ``x``) and, per variant (``rigid``, ``spring``; None if not
            computed), axis (``x``, ``y``) and loop (``velocity``, ``position``): the
            loop's margins (dB, deg; crossovers in rad/s and Hz) and poles, whether it
            meets the requirement (``meets_requirement``) and its closed-loop figures
            (:meth:`ClosedLoopFigures.to_dict`: ``bandwidth_rad_s``, ``bandwidth_hz``,
            ``kv_per_s``, ``dc_gain``, ``resonance_peaks``, disk margins); the position
            loop also gives ``following_error_in`` (in) and ``following_error_mil``
            (mils) at the feed. Non-finite numbers are None. ``loops`` names the
            controller's loops (the entries per axis: a PID's or a cylinder's one loop
            is ``position`` alone). On a machine of SI drive axes ``design`` is every
            controller value (:meth:`DriveDesign.as_table`), ``controller`` its name,
            ``spring`` None (the paper's shaft-spring variant is the paper servo's), and
            on a cylinder ``operating_point`` per axis says where it was linearised
            (:meth:`OperatingPoint.describe`: the piston's position from the retracted
            end, its fraction of the stroke, the direction, the hydraulic natural
            frequency there); a ball screw's ``rigid_screw`` (with ``compare``) the
            margins by axis and loop of the same axis with its screw rigid.

        Examples
        --------
        >>> import hydroservo as hs
        >>> data = hs.margins("A").to_dict()
        >>> data["meets_requirement"], data["feed_in_per_s"]
        (True, 0.4)
        """

        def loop_entry(variant, name, loop):
            margins_ = self.loop(name, loop, variant)
            entry = {
                **margins_.to_dict(),
                "meets_requirement": self.requirement.loop_met(margins_),
                **self.closed_loop(name, loop, variant).to_dict(),
            }
            if loop == "position":
                error = self.following_error_in(name, variant)
                entry["following_error_in"] = error
                entry["following_error_mil"] = 1e3 * error
            return entry

        def block(variant):
            if getattr(self, variant) is None:
                return None
            entries = {
                name: {loop: loop_entry(variant, name, loop) for loop in self.loops}
                for name in self.axis_names
            }
            return {name: entries.get(name, entries["x"]) for name in ("x", "y")}

        drive = isinstance(self.design, DriveDesign)
        data = {
            "design": self.design.as_table() if drive else self.design.as_dict(),
            **({"controller": self.design.controller} if drive else {}),
            "machine": self.machine_name,
            "requirement": self.requirement.to_dict(),
            "primary": self.primary,
            "meets_requirement": self.meets_requirement,
            "feed_in_per_s": self.feed_in_per_s,
            "axes_identical": self.axis_names == ("x",),
            "loops": list(self.loops),
            "rigid": block("rigid"),
            "spring": block("spring"),
        }
        points = self.operating_points()
        if points:
            data["operating_point"] = points
        if self.rigid_screw is not None:
            data["rigid_screw"] = self._rigid_screw_block()
        return json_ready(data)

    def _rigid_screw_block(self) -> dict:
        """The rigid-screw comparison's margins by axis and loop (as the JSON has them)."""
        entries = {
            name: {
                loop: {
                    **getattr(axis, loop).to_dict(),
                    "meets_requirement": self.requirement.loop_met(getattr(axis, loop)),
                }
                for loop in self.loops
            }
            for name, axis in zip(self.axis_names, self.rigid_screw)
        }
        return {name: entries.get(name, entries["x"]) for name in ("x", "y")}

    def operating_points(self) -> dict[str, dict] | None:
        """Where each cylinder axis was linearised.

        Returns
        -------
        dict or None
            :meth:`OperatingPoint.describe` by axis (``x``, ``y``); None for a machine
            without cylinders (a result read back from JSON: what it was written with).
        """
        if self.operating is None or self.machine is None:
            return self._cache.get("operating_points")
        return {
            name: self.operating.describe(getattr(self.machine, name).plant)
            for name in ("x", "y")
            if is_cylinder(getattr(self.machine, name).plant)
        } or None

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> MarginsResult:
        """Read back a result that :meth:`to_dict` wrote.

        The margins, closed-loop figures and feed are read back, not recomputed; the
        result has no machine object, so it cannot compute more (:meth:`plot` and
        :meth:`closed_loop` of a figure not written raise ValueError).

        Parameters
        ----------
        data : dict
            What :meth:`to_dict` returned (or its JSON, parsed).

        Returns
        -------
        MarginsResult
            The result, its ``machine`` None.

        Examples
        --------
        >>> import hydroservo as hs
        >>> data = hs.margins("A").to_dict()
        >>> again = hs.MarginsResult.from_dict(data)
        >>> again.meets_requirement, round(again.closed_loop("x", "position").kv, 2)
        (True, 31.37)
        """

        names = tuple(next(b for b in (data["rigid"], data["spring"]) if b is not None))
        if data.get("axes_identical", False):
            names = ("x",)
        loops = tuple(data.get("loops", LOOP_NAMES))

        def axis(entries) -> AxisMargins:
            position = LoopMargins.from_dict(entries["position"])
            if "velocity" not in loops:  # one loop: both entries are it
                return AxisMargins(position, position)
            return AxisMargins(LoopMargins.from_dict(entries["velocity"]), position)

        def variant(block):
            return None if block is None else tuple(axis(block[name]) for name in names)

        points = data.get("operating_point")
        screw = data.get("rigid_screw")
        result = cls(
            _design_from_dict(data),
            data["machine"],
            names,
            variant(data["rigid"]),
            variant(data["spring"]),
            StabilityRequirement.from_dict(data["requirement"]),
            data.get("primary", "rigid"),
            loops=loops,
            operating=OperatingPoint.from_dict(points["x" if "x" in points else "y"])
            if points
            else None,
            rigid_screw=None if screw is None else variant(screw),
        )
        feed = _feed_from_dict(data)
        if feed is not None:
            result._cache["feed"] = feed
        if points:
            result._cache["operating_points"] = points
        for kind in ("rigid", "spring"):
            for name in names if data[kind] is not None else ():
                loops_ = data[kind][name]
                for loop in loops:
                    if "kv_per_s" in loops_[loop]:
                        result._cache[(kind, name, loop)] = ClosedLoopFigures.from_dict(
                            loops_[loop]
                        )
        return result

    def plot(
        self,
        path: str | Path | None = None,
        *,
        ax=None,
        spring: bool | None = None,
        hz: bool = False,
        closed_loop: bool = False,
    ):
        """Draw the Bode plot of both open loops of every axis, the margins marked.

        See :func:`~hydroservo.model.stability.bode.bode_plot`: gain (dB) and phase (deg)
        against frequency, one curve per loop and axis.

        Parameters
        ----------
        path : str or Path, optional
            Write the figure there (PNG, SVG or PDF, by suffix); None: only draw it.
        ax : pair of matplotlib Axes, optional
            The gain and the phase axes to draw on (default: a new figure).
        spring : bool, optional
            Add the shaft-spring variant, dotted (default: when it was computed).
        hz : bool, optional
            Frequencies in Hz (default rad/s).
        closed_loop : bool, optional
            Add the closed loops T = L/(1+L), dash-dotted.

        Returns
        -------
        Drawn
            The figure, its two axes and the response curves
            (:class:`hydroservo.io.plots.Drawn`).

        Raises
        ------
        ValueError
            If the result has no machine to draw (read back by :meth:`from_dict`).

        Examples
        --------
        >>> import hydroservo as hs
        >>> drawn = hs.margins("A").plot("bode.png", hz=True)  # doctest: +SKIP
        """
        if self.machine is None:
            raise ValueError("this result has no machine to draw (loaded from JSON)")
        if self.machine.drive:
            from hydroservo.model.stability.drive_bode import drive_bode_plot

            return drive_bode_plot(
                self.design,
                self.machine,
                path,
                ax=ax,
                hz=hz,
                closed_loop=closed_loop,
                operating=self.operating,
            )
        with_spring = self.spring is not None if spring is None else spring
        return bode_plot(
            self.design,
            self.machine,
            path,
            spring=with_spring,
            ax=ax,
            hz=hz,
            closed_loop=closed_loop,
        )


def _design_from_dict(data: dict[str, Any]):
    """The design of a result's JSON: the paper's five values (and compensations), or a
    drive controller's values (``controller`` named; ``x.KEY``, ``y.KEY`` where the axes
    differ)."""
    if "controller" not in data:
        return Design(**data["design"])
    name = data["controller"]
    if name not in CONTROLLERS:
        raise InputError(f"margins JSON: unknown controller {name!r}")
    # json_ready wrote inf (a limit switched off: max_output) as None
    table = {k: math.inf if v is None else v for k, v in data["design"].items()}

    def axis(prefix: str):
        own = {k: v for k, v in table.items() if "." not in k}
        own.update({k[2:]: v for k, v in table.items() if k.startswith(prefix + ".")})
        return contracts.from_table(
            CONTROLLERS[name][0], own, f"margins JSON ({prefix} axis)", f"controller {name}"
        )

    return DriveDesign(name, axis("x"), axis("y"))


def _feed_from_dict(data: dict[str, Any]) -> float | None:
    """The feed of a result's JSON, in/s: its ``feed_in_per_s``, or the ``feed_mm_per_s``
    of a report in mm (``margins --json`` on an SI machine)."""
    if data.get("feed_in_per_s") is not None:
        return float(data["feed_in_per_s"])
    if data.get("feed_mm_per_s") is not None:
        return float(data["feed_mm_per_s"]) / MM_PER_IN
    return None


def margins_at_feed(
    design: Design | str | Path | dict,
    machine: Machine | str | Path = "paper",
    spring: bool = False,
    *,
    requirement: StabilityRequirement | None = None,
    compare: bool = False,
    feed: float | Callable[[], float] | None = None,
    operating: OperatingPoint | None = None,
) -> MarginsResult:
    """Margins of each axis (one entry when both axes are the same machine), with the
    feed the following error is taken at given by the caller.

    :func:`hydroservo.margins` is this with the feed read from a contour; the model
    itself loads no contours.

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
    feed : float or callable, optional
        The contour's feed, in/s, or a function of no arguments giving it, called when
        the following error is first asked for (:attr:`MarginsResult.feed`).
    operating : OperatingPoint, optional
        Where a cylinder axis is linearised (default mid-stroke, extending); refused on
        a machine without a cylinder axis.

    Returns
    -------
    MarginsResult
        The margins now; the closed-loop figures (:meth:`MarginsResult.closed_loop`) and
        following errors when first asked for (``to_dict`` asks for all).

    Raises
    ------
    InputError
        A bad design or machine, or an analysis that fails numerically for an axis (see
        :func:`~hydroservo.model.stability.margins.axis_margins`); on a machine of SI
        drive axes the shaft-spring variant (``spring``: the paper servo's), an operating
        point on a machine without a cylinder, one outside a cylinder's stroke.
    """
    machine = machine if isinstance(machine, Machine) else load_machine(machine)
    if not machine.drive:
        if operating is not None:
            raise InputError(
                f"machine {machine.name}: an operating point (piston position, direction) "
                "is a cylinder axis's"
            )
        design = as_design(design)
        names = ("x",) if _same_axes(machine, design) else ("x", "y")
        rigid = _axis_margins(design, machine, False) if (compare or not spring) else None
        with_spring = _axis_margins(design, machine, True) if (compare or spring) else None
        return MarginsResult(
            design,
            machine.name,
            names,
            rigid,
            with_spring,
            requirement or StabilityRequirement(),
            "spring" if spring else "rigid",
            machine,
            feed,
        )
    design = as_drive_design(machine, design)
    if spring:
        raise InputError(
            f"machine {machine.name}: the shaft-spring variant is the paper servo's (an SI "
            "drive axis has one linearisation, its own plant's)"
        )
    cylinders = [is_cylinder(axis.plant) for axis in machine.axes]
    if operating is not None and not any(cylinders):
        raise InputError(
            f"machine {machine.name}: an operating point (piston position, direction) is a "
            f"cylinder axis's; its {machine.x.plant_name} axes have one linearisation"
        )
    if any(cylinders) and operating is None:
        operating = OperatingPoint()
    screws = None
    if compare and all(isinstance(axis.plant, BallScrew) for axis in machine.axes):
        screws = tuple(
            rigid_screw_margins(getattr(machine, name).plant, getattr(design, name))
            for name in ("x", "y")[: 1 if _same_axes(machine, design) else 2]
        )
    return MarginsResult(
        design,
        machine.name,
        ("x",) if _same_axes(machine, design) else ("x", "y"),
        _axis_margins(design, machine, False, operating),
        None,
        requirement or StabilityRequirement(),
        "rigid",
        machine,
        feed,
        loop_names(design.x),
        operating,
        screws,
    )
