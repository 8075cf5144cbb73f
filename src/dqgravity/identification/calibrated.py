"""The result of a calibration (:func:`dqgravity.calibrate`): the corrected robot, its drives."""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from .._errors import InputError
from .._files import write_file
from .._typing import Array
from ..algebra.centroid import Centroid
from ..model.motors import Motor, motors_from_gains
from ..model.validate import as_float_array

if TYPE_CHECKING:
    from ..model.model import Model

__all__ = ["COM_CHANGE", "MASS_CHANGE", "Calibration", "LinkChange"]

#: A link's change is reported when its mass changes by more than this fraction ...
MASS_CHANGE = 0.10
#: ... or its centre of mass moves by more than this [m].
COM_CHANGE = 0.01


@dataclass(frozen=True)
class LinkChange:
    """A link's mass and centre of mass before (the prior) and after calibration."""

    link: str
    prior_mass: float
    mass: float
    prior_com: tuple[float, float, float]
    com: tuple[float, float, float]

    @property
    def changed(self) -> bool:
        """More than :data:`MASS_CHANGE` in mass or :data:`COM_CHANGE` in centre."""
        dm = abs(self.mass - self.prior_mass)
        moved = math.dist(self.com, self.prior_com)
        return dm > MASS_CHANGE * max(self.prior_mass, 1e-12) or moved > COM_CHANGE


@dataclass(frozen=True, eq=False)
class Calibration:
    """A robot calibrated from its own signals (:func:`calibrate`).

    Every per-joint array is (n,) in the order of ``model.joint_names``; a value the data
    do not determine is its prior (gains: the prior given, 1 by default; offsets and
    friction that were not asked for: 0) or NaN (friction asked for but not determined),
    and ``undetermined`` says which and why. Standard errors are NaN for values not fitted.
    """

    model: Model
    """The corrected robot (link centroids); kinematics as the prior's."""
    prior: Model
    """The robot given to :func:`calibrate`."""
    gains: Array
    """Drive gains ``g_i`` (n,): effort per unit of signal [N m or N per unit]."""
    offsets: Array
    """Signal offsets ``o_i`` (n,) [signal units]."""
    coulomb: Array
    """Coulomb friction ``c_i >= 0`` (n,) [N m or N]."""
    viscous: Array
    """Viscous friction ``v_i >= 0`` (n,) [N m s/rad or N s/m]."""
    gains_std: Array
    """The standard errors of ``gains`` (n,)."""
    offsets_std: Array
    """The standard errors of ``offsets`` (n,)."""
    coulomb_std: Array
    """The standard errors of ``coulomb`` (n,)."""
    viscous_std: Array
    """The standard errors of ``viscous`` (n,)."""
    residual_rms: Array
    """Root mean square (n,) of each joint's signal not explained [signal units]; a row at
    rest counts only by how far it leaves its static band."""
    undetermined: dict[str, str]
    """``"gain 'joint'"``, ``"coulomb 'joint'"``, ... -> why the data do not determine it."""
    notes: tuple[str, ...]
    """What the result rests on and what the data barely determine (e.g. that without a
    known payload no gain is fitted; a gain with a large standard error): no reason to
    distrust the result."""
    warnings: tuple[str, ...]
    """Reasons to distrust the result (:mod:`.plausibility`): a flipped or swapped column, a
    residual far above the noise, no consistent model, a gain far from the prior given;
    also emitted as :class:`PlausibilityWarning`."""
    base_parameters: Array
    """The identified base parameters (r,)."""
    base_std: Array
    """The standard errors of ``base_parameters`` (r,)."""
    base_matrix: Array
    """(r, 4 L): maps centroid parameters to the base parameters (after ``dynamics="fit"``
    (r, 10 L + n): every link's ten inertial parameters,
    :meth:`Model.inertial_parameters`, then the armatures)."""
    consistent: bool
    """The corrected model reproduces the base parameters exactly (else it is the
    consistent model nearest to them, and a warning says so)."""
    gravity: Array
    """Gravity (3,) in the world frame [m/s^2] of the calibration; :meth:`signal`,
    :meth:`band` and :meth:`torque` use it."""
    base_orientation: Array
    """The base's orientation (w, x, y, z) in the world of the calibration, used likewise."""
    n_samples: int
    """The number of poses fitted."""
    condition_number: float
    """Of the fit's last linearised system, its columns scaled to unit norm (the ratio of
    its extreme singular values)."""
    dynamics: str = "none"
    """How the fit treated the motion's efforts (``calibrate(dynamics=...)``): ``"prior"``
    took the prior inertias' off the signals, ``"none"`` fitted a robot at rest, ``"fit"``
    identified the link inertias and the joint armatures too. Except after ``"fit"`` the
    corrected model keeps the prior's rotational inertias about each centre of mass and its
    armatures; :meth:`signal` and :meth:`torque` include its motion efforts when given
    ``qdd``."""
    payload: Mapping[str, Centroid] = field(default_factory=dict)
    """The known payload as fitted and used, per link all its loads together: a load given
    as a mass only (``known_payload={link: mass}``) with its fitted centre of mass."""
    payload_com_std: Mapping[str, Array] = field(default_factory=dict)
    """The standard errors [m] (3,) of those centres of mass: 0 for a load given whole (a
    link carrying both kinds: the fitted one's share of it)."""
    masses_withheld: str = ""
    """Why ``model`` is the prior (``""`` when it is the corrected model): the signals'
    unit is unknown (no known payload, no gains given, not declared to be efforts), so the
    masses would be divided by the unknown gains. It says how to fix it; also in
    ``notes``. :meth:`write_urdf` then refuses to write."""
    static: Array = field(default_factory=lambda: np.zeros(0))
    """Static friction ``S_i >= c_i`` (n,) [N m or N] (empty: not given): at rest
    (``|qd_i| < rest_speed``) the joint holds any friction in ``[-S_i, S_i]``
    (:mod:`dqgravity.identification.holding`); NaN for a joint never at rest, 0 when
    friction was not asked for. :meth:`signal` predicts the band's centre there,
    :meth:`band` its edges."""
    static_std: Array = field(default_factory=lambda: np.zeros(0))
    """The standard errors of ``static`` (n,)."""
    rest_speed: float = 0.0
    """The speed [rad/s or m/s] below which a joint counted as at rest."""
    bounded: tuple[str, ...] = ()
    """The friction held at its bound: ``"coulomb 'joint'"`` or ``"viscous 'joint'"`` at 0
    (the data alone would make it negative; a note says by how much), ``"static 'joint'"``
    at the joint's Coulomb friction."""

    def _pose(self) -> dict[str, Any]:
        return {"gravity": self.gravity, "base_orientation": self.base_orientation}

    def _friction(self, qd: ArrayLike | None, shape: tuple[int, ...]) -> Array:
        if qd is None:
            return np.zeros(shape)
        v = as_float_array(qd, "qd")
        if v.shape[-1:] != (self.model.n,):
            raise InputError(f"qd has shape {v.shape}; its last axis must be {self.model.n}")
        c = np.nan_to_num(self.coulomb)
        visc = np.nan_to_num(self.viscous)
        sliding = np.where(np.abs(v) < self.rest_speed, 0.0, np.sign(v))  # at rest: the band
        out: Array = c * sliding + visc * v
        return out

    def band(
        self,
        q: ArrayLike,
        qd: ArrayLike | None = None,
        qdd: ArrayLike | None = None,
        payload: Mapping[str, Any] | None = None,
    ) -> tuple[Array, Array]:
        """The lowest and highest signals (..., n) each (..., n) the corrected model allows
        at ``q``: at rest (``qd`` not given, or ``|qd_i| < rest_speed``) the joint holds any
        friction within its static band, so its signal is anywhere in :meth:`signal` ``+-
        static_i / |g_i|``; a moving joint's band is the one signal :meth:`signal` predicts.
        A joint whose static friction is not determined (NaN) gets a band of no width."""
        centre = self.signal(q, qd, qdd, payload)
        static = np.nan_to_num(self.static) if len(self.static) else np.zeros(self.model.n)
        half = np.broadcast_to(static / np.abs(self.gains), centre.shape)
        if qd is not None:
            v = as_float_array(qd, "qd")
            half = np.where(np.abs(v) < self.rest_speed, half, 0.0)
        return centre - half, centre + half

    def torque(
        self,
        signal: ArrayLike,
        qd: ArrayLike | None = None,
        qdd: ArrayLike | None = None,
        *,
        q: ArrayLike | None = None,
    ) -> Array:
        """Joint efforts (..., n) from drive signals (..., n): ``g_i (s_i - o_i)``.

        With ``qd``, the friction ``c_i sign(qd_i) + v_i qd_i`` is taken off: the result is
        then the effort that reaches the links (gravity, motion and external forces). At
        rest (``|qd_i| < rest_speed``) the holding friction is unknown within
        ``+-static_i``: none is taken off, and the result is known to that band. With
        ``qdd`` (and the poses ``q`` and velocities ``qd`` it needs), the corrected model's
        motion efforts (inverse dynamics minus gravity) are taken off too: what remains is
        gravity and the external forces.
        """
        s = as_float_array(signal, "signal")
        if s.shape[-1:] != (self.model.n,):
            raise InputError(f"signal has shape {s.shape}; its last axis must be {self.model.n}")
        out: Array = self.gains * (s - self.offsets) - self._friction(qd, s.shape)
        if qdd is not None:
            if q is None or qd is None:
                raise InputError(
                    "torque(signal, qd, qdd) takes the motion's efforts off, which needs the "
                    "poses too: pass q=..."
                )
            out = out - self._motion(q, qd, qdd, None)
        return out

    def _motion(self, q: ArrayLike, qd: ArrayLike | None, qdd: ArrayLike, payload: Any) -> Array:
        """The corrected model's motion efforts: inverse dynamics minus gravity."""
        pose = {**self._pose(), "payload": payload}
        qa = as_float_array(q, "q")
        v = np.zeros(qa.shape) if qd is None else qd
        out: Array = self.model.inverse_dynamics(q, v, qdd, **pose) - self.model.gravity_torques(
            q, **pose
        )
        return out

    def signal(
        self,
        q: ArrayLike,
        qd: ArrayLike | None = None,
        qdd: ArrayLike | None = None,
        payload: Mapping[str, Any] | None = None,
    ) -> Array:
        """The signals (..., n) the corrected model predicts at poses ``q`` (..., n).

        ``s_i = (tau_i + c_i sign(qd_i) + v_i qd_i) / g_i + o_i`` with ``tau`` the
        corrected model's gravity efforts carrying ``payload`` ({link: Centroid}), and with
        ``qdd`` its inverse dynamics (gravity and the motion's efforts) at ``q, qd, qdd``.
        At rest (``qd`` not given, or ``|qd_i| < rest_speed``) ``sign`` is 0: the signal
        predicted is the centre of the static band, the measured one anywhere in
        :meth:`band`.
        """
        tau = self.model.gravity_torques(q, payload=payload, **self._pose())
        if qdd is not None:
            tau = tau + self._motion(q, qd, qdd, payload)
        out: Array = (tau + self._friction(qd, tau.shape)) / self.gains + self.offsets
        return out

    def motors(self) -> tuple[Motor | None, ...]:
        """A :class:`~dqgravity.Motor` per joint from the identified gains and offsets:
        ``current(tau) = tau / g_i + o_i`` in the signal's units; ``None`` (no motor) for a
        joint whose gain is zero or not determined by the data (listed in ``undetermined``:
        its prior is no measurement). :meth:`write_motors` saves them as a motors file that
        says why a joint has none; :func:`dqgravity.write_motors` saves them without."""
        gains = [
            math.nan if f"gain {name!r}" in self.undetermined else float(g)
            for name, g in zip(self.model.joint_names, self.gains, strict=True)
        ]
        return motors_from_gains(gains, self.offsets)

    def write_motors(self, path: str | os.PathLike[str]) -> None:
        """Write :meth:`motors` as a motors file (TOML for ``.toml``, else JSON; see
        :func:`dqgravity.write_motors`). A joint left out because its gain is not
        determined gets a comment saying why (in TOML; JSON has no comments)."""
        from ..io.motors import write_motors

        notes = {
            name: f"no motor: the gain is not determined ({self.undetermined[key]})"
            for name in self.model.joint_names
            if (key := f"gain {name!r}") in self.undetermined
        }
        write_motors(path, self.model, self.motors(), notes=notes)

    def link_changes(self) -> tuple[LinkChange, ...]:
        """Every link with mass, before and after (``.changed`` flags the large changes)."""
        out = []
        for index, name in enumerate(self.model.link_names):
            old, new = self.prior.link_centroid[index], self.model.link_centroid[index]
            if old[0] <= 0.0 and new[0] <= 0.0:
                continue
            c_old = tuple(float(x) for x in old[1:] / old[0]) if old[0] > 0 else (0.0,) * 3
            c_new = tuple(float(x) for x in new[1:] / new[0]) if new[0] > 0 else (0.0,) * 3
            out.append(LinkChange(name, float(old[0]), float(new[0]), c_old, c_new))  # type: ignore[arg-type]
        return tuple(out)

    def write_urdf(self, path: str | os.PathLike[str]) -> tuple[str, ...]:
        """Write the corrected model: a copy of the robot's URDF with the new values.

        Only the ``<mass value>`` and the inertial ``<origin xyz>`` of the links that
        changed are edited, and with ``dynamics="fit"`` their ``<inertia>`` (in the axes
        of the inertial origin's ``rpy``); every other byte stays. The joint armatures are
        not written: URDF has no element for them (they are in ``model.joint_armature``).
        A model that did not come from a URDF (MJCF, DH, built in code) is written as JSON:
        ``{"model", "source", "links": {name: {"mass", "com"}}}`` (with ``"inertia"``, the
        six numbers about the centre of mass, after ``dynamics="fit"``). Returns the names
        of the links written. Raises :class:`InputError` when the masses are withheld
        (:attr:`masses_withheld`), and :class:`ParseError` naming the link when a corrected
        value is one the loader would refuse (the file is loaded in memory before it
        replaces anything).
        """
        from ..io.load import root_element
        from ..io.urdf.writer import check_link, write_link_centroids

        if self.masses_withheld:
            raise InputError(f"{os.fspath(path)} not written: {self.masses_withheld}")
        source = self.prior.source_file
        if source is not None and root_element(source) == "robot":
            return write_link_centroids(
                self.model,
                source,
                path,
                prior=np.asarray(self.prior.link_centroid),
                prior_inertia=np.asarray(self.prior.link_inertia),
            )
        links: dict[str, dict[str, Any]] = {}
        for index, name in enumerate(self.model.link_names):
            check_link(np.asarray(self.model.link_centroid[index]), os.fspath(path), name)
        for change in self.link_changes():
            links[change.link] = {"mass": change.mass, "com": list(change.com)}
            if self.dynamics == "fit":
                index = self.model.link_index(change.link)
                links[change.link]["inertia"] = [float(x) for x in self.model.link_inertia[index]]
        doc = {"model": self.model.name, "source": source, "links": links}
        text = json.dumps(doc, indent=2, allow_nan=False) + "\n"
        if json.loads(text) != doc:  # pragma: no cover - json round-trips finite floats
            raise InputError(f"{os.fspath(path)}: the links' values do not read back")
        write_file(path, text.encode())
        return tuple(links)
