"""The arm in the 3D view: the backend's arm (``State.arm``), drawn from its URDF's meshes at its
base (``State.arm_base``), posed by the state's joints matched by name (``State.joint_names``).

The console starts with the parameter file's arm and switches when a state names another one of
:mod:`sim.arm.registry` (a backend started with ``--arm panda``, say). A URDF the console does
not have (a backend's ``--arm-urdf``) is not drawn; :attr:`ArmView.missing` names it, and the
panel says so. Joints of the URDF that the state does not name (a hand's fingers, not on the
chain to the magnet) stay at zero.
"""

from __future__ import annotations

import logging
import warnings
from collections.abc import Callable

import numpy as np
import viser
import yourdfpy
from viser.extras import ViserUrdf

from server import protocol as proto
from sim.errors import MagcapError
from sim.params import Params, load_params

log = logging.getLogger("app.arm")

#: Joint changes below this are not sent to the browser [rad] (a still arm costs no re-render).
ANGLE_QUANTUM_RAD = 1e-4
#: Base moves below this are not sent [m].
BASE_QUANTUM_M = 1e-6

UrdfLoader = Callable[[Params], yourdfpy.URDF]


class ArmView:
    """The arm's meshes under ``/arm`` in ``server``'s scene.

    Args:
        server: The console's viser server.
        params: The parameter file's arm, drawn until a state names another.
        load: Loads an arm's URDF with its meshes (:func:`app.scene.load_urdf`).
        urdf: The parameter file's arm already loaded (tests share one), or None.
    """

    def __init__(
        self,
        server: viser.ViserServer,
        params: Params,
        load: UrdfLoader,
        urdf: yourdfpy.URDF | None = None,
    ) -> None:
        self.server = server
        self._load = load
        self.root = server.scene.add_frame("/arm", show_axes=False)
        self.name: str = params.arm.name
        """The arm drawn (or wanted, when :attr:`missing`)."""
        self.missing: str | None = None
        """Why the state's arm is not drawn (its URDF is not known here), or None."""
        self._urdf: ViserUrdf | None = None
        self._actuated: tuple[str, ...] = ()
        self._last_q: np.ndarray | None = None
        self._base: np.ndarray | None = None
        self._show(urdf if urdf is not None else load(params))

    @property
    def joint_names(self) -> tuple[str, ...]:
        """The drawn URDF's actuated joints, in the order its configuration takes them."""
        return self._actuated

    def _remove(self) -> None:
        if self._urdf is None:
            return
        with warnings.catch_warnings():  # it removes each mesh after the frame holding it
            warnings.filterwarnings("ignore", "Attempted to remove already removed node")
            self._urdf.remove()
        self._urdf = None

    def _show(self, urdf: yourdfpy.URDF) -> None:
        self._remove()
        self._urdf = ViserUrdf(self.server, urdf, root_node_name="/arm")
        self._actuated = tuple(urdf.actuated_joint_names)
        self._last_q = None

    def _switch(self, name: str) -> None:
        self.name = name
        try:
            params = load_params(arm=name)
        except MagcapError as error:  # not one of the registry's arms: a user's URDF
            log.warning("the backend's arm %r is not drawn: %s", name, error)
            self.missing = f"arm {name!r} not drawn: its URDF is not known to this console"
            self._remove()
            return
        self.missing = None
        self._show(self._load(params))
        log.info("drawing the backend's arm %s", name)

    def update(self, s: proto.State) -> None:
        """Apply one state: the arm it names, its base, its joints."""
        if s.arm is not None and s.arm != self.name:
            self._switch(s.arm)
        if s.arm_base is not None:
            base = np.asarray(s.arm_base, dtype=float)
            if self._base is None or np.abs(base - self._base).max() > BASE_QUANTUM_M:
                self.root.position = base
                self._base = base
        if self._urdf is None:
            return
        q = self.configuration(s)
        if self._last_q is None or np.abs(q - self._last_q).max() > ANGLE_QUANTUM_RAD:
            self._urdf.update_cfg(q)
            self._last_q = q

    def configuration(self, s: proto.State) -> np.ndarray:
        """The drawn URDF's configuration for ``s``: each actuated joint's angle by name (zero
        for joints the state does not name); by position when the state names none."""
        q = np.asarray(s.q, dtype=float)
        if not s.joint_names:
            out = np.zeros(len(self._actuated))
            out[: min(len(q), len(out))] = q[: len(out)]
            return out
        by_name = dict(zip(s.joint_names, q, strict=False))
        return np.array([by_name.get(name, 0.0) for name in self._actuated])


__all__ = ["ANGLE_QUANTUM_RAD", "ArmView"]
