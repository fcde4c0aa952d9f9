"""The hand model as one object: pose -> joints, surface distance, derivatives.

>>> from handtrack.io.hand_file import default_hand
>>> model = HandModel.full(default_hand())
>>> a = model.zero_pose()
>>> d, grad, jac = model.distance_and_jacobian(points, a)   # (N,), (N, 3), (N, 26)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from handtrack.model import kernels
from handtrack.model.ellipsoid import DISTANCES, distance_kind
from handtrack.model.hand import HandMeasurements
from handtrack.model.skeleton import (
    DEFAULT_BLEND_MM,
    ArticulatedModel,
    build_full_model,
    build_glove_model,
    build_single_model,
)


@dataclass
class PoseState:
    """Everything a pose fixes, computed once and shared by the evaluations.

    Attributes
    ----------
    params : ndarray, shape (P,)
    Rb : ndarray, shape (B, 3, 3)
        World orientation of each bone.
    cb : ndarray, shape (B, 3)
        World position of each bone's origin (mm).
    twists : ndarray, shape (P, 6)
        ``(w, v)``: a point fixed to a bone moved by parameter ``a`` moves at
        ``v_a + w_a x X`` per unit of ``a``.
    centers : ndarray, shape (E, 3)
        World centres of the ellipsoids.
    world_to_local : ndarray, shape (E, 3, 3)
        Rotation taking ``X - centre`` to each ellipsoid's own frame.
    """

    params: np.ndarray
    Rb: np.ndarray
    cb: np.ndarray
    twists: np.ndarray
    centers: np.ndarray
    world_to_local: np.ndarray


class HandModel:
    """An articulated metaball model (report 3): full, glove or single ellipsoid.

    Parameters
    ----------
    arch : ArticulatedModel
        The model's arrays (see :mod:`handtrack.model.skeleton`).
    hand : HandMeasurements, optional
        The measurements it was built from.
    distance : {'d3', 'radial', 'sampson'}
        The ellipsoid distance blended (:mod:`handtrack.model.ellipsoid`).
    """

    def __init__(self, arch: ArticulatedModel, hand: HandMeasurements | None = None,
                 distance: str = "d3"):
        self.arch = arch
        self.hand = hand
        self.distance_name = distance
        # the metaball's per-ellipsoid selection and Jacobian layout, fixed by the tree
        self._chains = kernels.bone_chains(arch.ell_bone, arch.bone_parent)
        self._prep = kernels.metaball_prepare(arch.ell_links, self._chains, arch.bone_dofs,
                                              arch.n_params)

    @property
    def distance_name(self) -> str:
        """The ellipsoid distance blended (:data:`handtrack.model.ellipsoid.DISTANCES`):
        ``'d3'`` (the report's), ``'radial'`` or ``'sampson'`` (smooth across the
        surface); settable."""
        return DISTANCES[self._kind]

    @distance_name.setter
    def distance_name(self, name: str) -> None:
        self._kind = distance_kind(name)

    # -- construction -------------------------------------------------------
    @classmethod
    def full(cls, hand: HandMeasurements, blend: float = DEFAULT_BLEND_MM,
             palm_ellipsoids: int = 1) -> "HandModel":
        """The 26-DOF hand with 16 ellipsoids (18 with ``palm_ellipsoids=3``)."""
        return cls(build_full_model(hand, blend=blend, palm_ellipsoids=palm_ellipsoids), hand)

    @classmethod
    def glove(cls, hand: HandMeasurements, blend: float = DEFAULT_BLEND_MM) -> "HandModel":
        """The 9-DOF three-ellipsoid glove."""
        return cls(build_glove_model(hand, blend=blend), hand)

    @classmethod
    def single(cls, hand: HandMeasurements, blend: float = DEFAULT_BLEND_MM) -> "HandModel":
        """The 6-DOF single ellipsoid."""
        return cls(build_single_model(hand, blend=blend), hand)

    # -- description --------------------------------------------------------
    @property
    def n_params(self) -> int:
        return self.arch.n_params

    @property
    def param_names(self) -> tuple:
        return self.arch.param_names

    @property
    def lower(self) -> np.ndarray:
        return self.arch.lower

    @property
    def upper(self) -> np.ndarray:
        return self.arch.upper

    @property
    def n_ellipsoids(self) -> int:
        return self.arch.n_ellipsoids

    def zero_pose(self, translation=(0.0, 0.0, 0.0), rotvec=(0.0, 0.0, 0.0)) -> np.ndarray:
        """A pose vector with every angle 0: the flat open hand, shape (P,)."""
        a = np.zeros(self.n_params)
        a[0:3] = translation
        a[3:6] = rotvec
        return a

    # -- evaluation ---------------------------------------------------------
    def pose(self, params) -> PoseState:
        """Bone transforms, twists and world ellipsoids for ``params``."""
        if isinstance(params, PoseState):
            return params
        m = self.arch
        a = np.ascontiguousarray(params, dtype=np.float64).reshape(m.n_params)
        Rb, cb, tw, C, A = kernels.pose_arrays(a, m.bone_parent, m.bone_origin, m.bone_dofs,
                                               m.dof_axis, m.mirror, m.bone_cup, m.cup_gain,
                                               m.cup_axis, m.cup_pivot, m.ell_bone,
                                               m.ell_center, m.ell_axes)
        return PoseState(a, Rb, cb, tw, C, A)

    def joints(self, params) -> np.ndarray:
        """World positions of the 21 joints, shape (21, 3) (mm)."""
        st = self.pose(params)
        m = self.arch
        return kernels.attached_points(m.joint_rest, m.joint_bone, m.bone_origin, st.Rb, st.cb)

    def joints_and_jacobian(self, params):
        """The 21 joints (21, 3) and their derivatives (21, 3, P)."""
        st = self.pose(params)
        X = self.joints(st)
        J = kernels.attached_jacobian(X, self.arch.joint_bone, self.arch.bone_params,
                                      st.twists, self.n_params)
        return X, J

    def _points(self, points):
        return np.ascontiguousarray(np.asarray(points, dtype=np.float64).reshape(-1, 3))

    def _metaball(self, points, params, mode: int, parallel: bool = False, normal=None):
        """Run the metaball kernel: ``mode`` 0 distance, 1 and gradient, 2 and Jacobian,
        3 and the Jacobian's normal equations (``normal``, see ``kernels.metaball_fast``)."""
        st = self.pose(params)
        m = self.arch
        X = self._points(points)
        n = X.shape[0]
        best = np.empty(n, dtype=np.int64)
        d = np.empty(n)
        g = np.empty((n if mode in (1, 2) else 0, 3))  # mode 3 needs no gradient out
        J = np.empty((n if mode == 2 else 0, m.n_params))
        if normal is None:
            normal = (0.0, 1.0, np.zeros((0, 0)), np.zeros(0), np.zeros(0))
        if parallel:
            from handtrack.model.kernels_parallel import metaball_fast_parallel as run
        else:
            run = kernels.metaball_fast
        run(X, st.centers, st.world_to_local, m.ell_half, self._prep, m.bone_dofs, st.twists,
            m.blend, mode, best, d, g, J, normal, self._kind)
        return d, g, J, best

    def distance(self, points, params, *, parallel: bool = False) -> np.ndarray:
        """Signed metaball distance of each point to the surface, shape (N,) (mm).

        ``parallel=True`` spreads the points over numba's threads (same numbers).
        """
        return self._metaball(points, params, 0, parallel)[0]

    def distance_and_gradient(self, points, params, *, parallel: bool = False):
        """Distance (N,) and its gradient in X, ``d d / d X`` (N, 3)."""
        d, g, _, _ = self._metaball(points, params, 1, parallel)
        return d, g

    def distance_and_jacobian(self, points, params, *, parallel: bool = False):
        """Distance, its gradient in X and its Jacobian in the parameters.

        One core by default (about 1 ms for 10,000 points on the full model);
        ``parallel=True`` spreads the points over numba's threads.

        Returns
        -------
        d : ndarray, shape (N,)
        grad : ndarray, shape (N, 3)
            ``d d / d X``.
        jac : ndarray, shape (N, P)
            ``d d / d params`` (per radian for angles, per mm for translation).
        """
        d, g, J, _ = self._metaball(points, params, 2, parallel)
        return d, g, J

    def distance_normal_equations(self, points, params, robust_mm: float | None = None,
                                  scale: float = 1.0):
        """Distance and the normal equations of its Jacobian, without forming the Jacobian.

        For the rows ``r_i = s * d_i`` (or, with ``robust_mm = c``, Huber's
        square-root residuals ``s * sign(d) sqrt(rho(d))`` and their Jacobian
        ``s * rho'(d) / (2 sqrt(rho)) * dd/da``, as
        :func:`handtrack.fit.energy.huber`), the sums ``J^T J`` and
        ``J^T r`` that a Gauss-Newton step needs: equal to forming
        :meth:`distance_and_jacobian`'s ``J`` and multiplying, but each point
        adds only the columns of the bones that move it, and nothing of size
        (N, P) is written. One core.

        Parameters
        ----------
        points : array_like, shape (N, 3)
        params : array_like or PoseState
        robust_mm : float, optional
            Huber scale ``c`` (mm); None for plain squares.
        scale : float
            The rows' factor ``s``.

        Returns
        -------
        d : ndarray, shape (N,)
            The distances (mm), unscaled.
        H : ndarray, shape (P, P)
            ``J^T J`` of the scaled (robust) rows.
        b : ndarray, shape (P,)
            ``J^T r``.
        r : ndarray, shape (N,)
            The scaled (robust) rows.
        """
        P = self.n_params
        H = np.zeros((P, P))
        b = np.zeros(P)
        X = self._points(points)
        r = np.empty(X.shape[0])
        c = float(robust_mm) if robust_mm is not None else 0.0
        d, _, _, _ = self._metaball(X, params, 3, False, (c, float(scale), H, b, r))
        return d, H, b, r

    def closest_ellipsoid(self, points, params) -> np.ndarray:
        """Index of each point's closest ellipsoid (by ``d3``), shape (N,).

        The metaball's selection is this ellipsoid and those linked to it.
        """
        st = self.pose(params)
        X = self._points(points)
        best = np.empty(X.shape[0], dtype=np.int64)
        kernels.closest_ellipsoid(X, st.centers, st.world_to_local, self.arch.ell_half, best)
        return best

    def ellipsoids(self, params):
        """World ellipsoids: centres (E, 3), axes (E, 3, 3) as columns, half lengths (E, 3)."""
        st = self.pose(params)
        return st.centers, np.transpose(st.world_to_local, (0, 2, 1)), self.arch.ell_half.copy()

    # -- points fixed to bones (the E2 term's model points) ----------------
    def attach(self, points, params):
        """Fix world points to the bone of their closest ellipsoid.

        Returns
        -------
        local : ndarray, shape (N, 3)
            The points in the rest hand frame.
        bones : ndarray of int, shape (N,)
        """
        st = self.pose(params)
        X = self._points(points)
        bones = self.arch.ell_bone[self.closest_ellipsoid(X, st)]
        Rb, cb = st.Rb[bones], st.cb[bones]
        local = self.arch.bone_origin[bones] + np.einsum("nji,nj->ni", Rb, X - cb)
        return local, bones

    def attached_points(self, local, bones, params, jacobian: bool = False):
        """World positions (M, 3) of rest-frame points fixed to bones, and (M, 3, P)."""
        st = self.pose(params)
        m = self.arch
        local = self._points(local)
        bones = np.ascontiguousarray(bones, dtype=np.int64)
        X = kernels.attached_points(local, bones, m.bone_origin, st.Rb, st.cb)
        if not jacobian:
            return X
        return X, kernels.attached_jacobian(X, bones, m.bone_params, st.twists, m.n_params)

    def attached_arrays(self, params) -> tuple:
        """What compiled code needs to move points fixed to bones, at a pose.

        ``(bone_origin (B, 3), Rb (B, 3, 3), cb (B, 3), bone_params (B, Q),
        twists (P, 6))`` for :func:`handtrack.model.kernels.attached_points`
        and :func:`handtrack.model.kernels.attached_normal`.
        """
        st = self.pose(params)
        m = self.arch
        return m.bone_origin, st.Rb, st.cb, m.bone_params, st.twists

    def attached_normal_equations(self, X, bones, params, grad, d, robust_mm=None,
                                  scale: float = 1.0):
        """Normal equations of residuals of points fixed to bones, without their Jacobian.

        For residuals ``d`` (M,) of the attached points ``X`` (M, 3) (from
        :meth:`attached_points`) with gradient ``grad = d d / d X`` (M, 3),
        the rows ``scale * d`` (or Huber's square-root rows of scale
        ``robust_mm``, as :func:`handtrack.fit.energy.huber`) have Jacobian
        ``grad_m . dX_m/da``; this returns that Jacobian's ``J^T J`` and
        ``J^T r``, each point adding only its bone's parameters.

        Returns
        -------
        r : ndarray, shape (M,)
            The scaled (robust) rows.
        H : ndarray, shape (P, P)
        b : ndarray, shape (P,)
        """
        st = self.pose(params)
        m = self.arch
        P = m.n_params
        Xc = self._points(X)
        M = Xc.shape[0]
        H = np.zeros((P, P))
        b = np.zeros(P)
        r = np.empty(M)
        c = float(robust_mm) if robust_mm is not None else 0.0
        kernels.attached_normal(Xc, np.ascontiguousarray(grad, dtype=np.float64).reshape(M, 3),
                                np.ascontiguousarray(d, dtype=np.float64).reshape(M),
                                np.ascontiguousarray(bones, dtype=np.int64), m.bone_params,
                                st.twists, c, float(scale), H, b, r)
        return r, H, b
