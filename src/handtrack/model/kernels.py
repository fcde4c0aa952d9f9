"""numba kernels: forward kinematics, metaball distance and its Jacobian.

The pose's effect on the model is summarised, for each parameter ``a``, by a
*twist* ``(w_a, v_a)``: the world velocity of any point rigidly attached to a
bone moved by ``a`` is ``v_a + w_a x X``. Translations have ``w = 0``;
revolute joints ``w`` = the joint's world axis, ``v = -w x pivot``; the
global rotation vector's columns are those of the left Jacobian of SO(3).
A distance ``d(X)`` of a point to a shape moved by ``a`` then changes as
``-grad d . (v_a + w_a x X)``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from handtrack.model.ellipsoid import d3_local


@njit(cache=True)
def _rotation(ax, ay, az, theta):
    """Rotation by ``theta`` about the unit axis ``(ax, ay, az)``."""
    c = math.cos(theta)
    s = math.sin(theta)
    t = 1.0 - c
    R = np.empty((3, 3))
    R[0, 0] = c + ax * ax * t
    R[0, 1] = ax * ay * t - az * s
    R[0, 2] = ax * az * t + ay * s
    R[1, 0] = ay * ax * t + az * s
    R[1, 1] = c + ay * ay * t
    R[1, 2] = ay * az * t - ax * s
    R[2, 0] = az * ax * t - ay * s
    R[2, 1] = az * ay * t + ax * s
    R[2, 2] = c + az * az * t
    return R


@njit(cache=True)
def rotvec_to_matrix_and_jacobian(r):
    """``R = exp([r]x)`` and the left Jacobian ``Jl(r)`` of SO(3), both (3, 3)."""
    th2 = r[0] * r[0] + r[1] * r[1] + r[2] * r[2]
    th = math.sqrt(th2)
    K = np.zeros((3, 3))
    K[0, 1] = -r[2]
    K[0, 2] = r[1]
    K[1, 0] = r[2]
    K[1, 2] = -r[0]
    K[2, 0] = -r[1]
    K[2, 1] = r[0]
    K2 = K @ K
    if th < 1e-8:
        a = 1.0 - th2 / 6.0
        b = 0.5 - th2 / 24.0
        c = 1.0 / 6.0 - th2 / 120.0
    else:
        a = math.sin(th) / th
        b = (1.0 - math.cos(th)) / th2
        c = (th - math.sin(th)) / (th2 * th)
    R = np.eye(3) + a * K + b * K2
    Jl = np.eye(3) + b * K + c * K2
    return R, Jl


@njit(cache=True)
def forward(params, bone_parent, bone_origin, bone_dofs, dof_axis, mirror):
    """Bone poses and parameter twists for one pose.

    Returns
    -------
    Rb : ndarray, shape (B, 3, 3)
        World orientation of each bone (includes the mirror of a left hand).
    cb : ndarray, shape (B, 3)
        World position of each bone's origin (mm).
    tw : ndarray, shape (P, 6)
        Twist ``(w, v)`` of each parameter.
    """
    B = bone_parent.shape[0]
    P = params.shape[0]
    Rb = np.empty((B, 3, 3))
    cb = np.empty((B, 3))
    tw = np.zeros((P, 6))
    R, Jl = rotvec_to_matrix_and_jacobian(params[3:6])
    sgn = 1.0
    if mirror:
        sgn = -1.0
        for i in range(3):
            R[i, 2] = -R[i, 2]
    t = params[0:3]
    Rb[0] = R
    for i in range(3):
        cb[0, i] = t[i] + R[i, 0] * bone_origin[0, 0] + R[i, 1] * bone_origin[0, 1] \
            + R[i, 2] * bone_origin[0, 2]
    for k in range(3):
        tw[k, 3 + k] = 1.0
        w0 = Jl[0, k]
        w1 = Jl[1, k]
        w2 = Jl[2, k]
        tw[3 + k, 0] = w0
        tw[3 + k, 1] = w1
        tw[3 + k, 2] = w2
        # v = -w x t
        tw[3 + k, 3] = -(w1 * t[2] - w2 * t[1])
        tw[3 + k, 4] = -(w2 * t[0] - w0 * t[2])
        tw[3 + k, 5] = -(w0 * t[1] - w1 * t[0])
    for b in range(1, B):
        p = bone_parent[b]
        M = Rb[p].copy()
        for i in range(3):
            cb[b, i] = cb[p, i]
            for j in range(3):
                cb[b, i] += M[i, j] * (bone_origin[b, j] - bone_origin[p, j])
        for k in range(bone_dofs.shape[1]):
            a = bone_dofs[b, k]
            if a < 0:
                continue
            ax = dof_axis[a]
            w = sgn * (M @ ax)
            tw[a, 0] = w[0]
            tw[a, 1] = w[1]
            tw[a, 2] = w[2]
            tw[a, 3] = -(w[1] * cb[b, 2] - w[2] * cb[b, 1])
            tw[a, 4] = -(w[2] * cb[b, 0] - w[0] * cb[b, 2])
            tw[a, 5] = -(w[0] * cb[b, 1] - w[1] * cb[b, 0])
            M = M @ _rotation(ax[0], ax[1], ax[2], params[a])
        Rb[b] = M
    return Rb, cb, tw


@njit(cache=True)
def attached_points(local, bones, bone_origin, Rb, cb):
    """World positions of rest-frame points fixed to bones, shape (M, 3)."""
    M = local.shape[0]
    out = np.empty((M, 3))
    for m in range(M):
        b = bones[m]
        for i in range(3):
            s = cb[b, i]
            for j in range(3):
                s += Rb[b, i, j] * (local[m, j] - bone_origin[b, j])
            out[m, i] = s
    return out


@njit(cache=True)
def attached_jacobian(X, bones, bone_params, tw, P):
    """d X / d params of points fixed to bones, shape (M, 3, P).

    ``bone_params`` (B, Q): every parameter moving each bone (-1 pads).
    """
    M = X.shape[0]
    J = np.zeros((M, 3, P))
    for m in range(M):
        b = bones[m]
        for k in range(bone_params.shape[1]):
            a = bone_params[b, k]
            if a < 0:
                break
            w0 = tw[a, 0]
            w1 = tw[a, 1]
            w2 = tw[a, 2]
            J[m, 0, a] = tw[a, 3] + w1 * X[m, 2] - w2 * X[m, 1]
            J[m, 1, a] = tw[a, 4] + w2 * X[m, 0] - w0 * X[m, 2]
            J[m, 2, a] = tw[a, 5] + w0 * X[m, 1] - w1 * X[m, 0]
    return J


@njit(cache=True)
def world_ellipsoids(ell_bone, ell_center, ell_axes, bone_origin, Rb, cb):
    """World centres (E, 3) and world->local rotations (E, 3, 3) of the ellipsoids."""
    E = ell_bone.shape[0]
    C = np.empty((E, 3))
    A = np.empty((E, 3, 3))
    for e in range(E):
        b = ell_bone[e]
        for i in range(3):
            s = cb[b, i]
            for j in range(3):
                s += Rb[b, i, j] * (ell_center[e, j] - bone_origin[b, j])
            C[e, i] = s
        W = Rb[b] @ ell_axes[e]  # columns: world directions of the half axes
        A[e] = W.T
    return C, A


@njit(cache=True, fastmath=True)
def _closest(points, C, A, H, Rmin, best, dbest):
    """Pass 1: the closest ellipsoid (by d3) of every point, ellipsoid-major."""
    N = points.shape[0]
    E = C.shape[0]
    for i in range(N):
        dbest[i] = np.inf
    for e in range(E):
        a00 = A[e, 0, 0]
        a01 = A[e, 0, 1]
        a02 = A[e, 0, 2]
        a10 = A[e, 1, 0]
        a11 = A[e, 1, 1]
        a12 = A[e, 1, 2]
        a20 = A[e, 2, 0]
        a21 = A[e, 2, 1]
        a22 = A[e, 2, 2]
        c0 = C[e, 0]
        c1 = C[e, 1]
        c2 = C[e, 2]
        ih0 = 1.0 / H[e, 0]
        ih1 = 1.0 / H[e, 1]
        ih2 = 1.0 / H[e, 2]
        r = Rmin[e]
        for i in range(N):
            x = points[i, 0] - c0
            y = points[i, 1] - c1
            z = points[i, 2] - c2
            px = a00 * x + a01 * y + a02 * z
            py = a10 * x + a11 * y + a12 * z
            pz = a20 * x + a21 * y + a22 * z
            ux = px * ih0
            uy = py * ih1
            uz = pz * ih2
            q = math.sqrt(ux * ux + uy * uy + uz * uz)
            n = math.sqrt(px * px + py * py + pz * pz)
            if q >= 1.0:
                d = n - n / q
            else:
                d = (q - 1.0) * r
            if d < dbest[i]:
                dbest[i] = d
                best[i] = e


@njit(cache=True)
def metaball(points, C, A, H, links, ell_params, tw, blend, want_jac, P):
    """The metaball distance, its gradient and its Jacobian (report 3.2).

    ``d(X) = -s log sum_e exp(-d3_e(X) / s)`` over the selected ellipsoids:
    the closest one and those linked to it by a bone.

    Returns
    -------
    d : (N,) ; g : (N, 3) gradient wrt X ; J : (N, P) (empty when not wanted)
    sel : (N,) index of each point's closest ellipsoid
    """
    N = points.shape[0]
    E = C.shape[0]
    Rmin = np.empty(E)
    for e in range(E):
        Rmin[e] = min(H[e, 0], min(H[e, 1], H[e, 2]))
    best = np.zeros(N, dtype=np.int64)
    dbest = np.empty(N)
    _closest(points, C, A, H, Rmin, best, dbest)
    L = links.shape[1]
    Q = ell_params.shape[1]
    d_out = np.empty(N)
    g_out = np.empty((N, 3))
    if want_jac:
        J = np.zeros((N, P))
    else:
        J = np.zeros((0, P))
    sel = np.empty(L + 1, dtype=np.int64)
    de = np.empty(L + 1)
    ge = np.empty((L + 1, 3))
    G = np.zeros((P, 3))
    inv_s = 1.0 / blend
    for i in range(N):
        X0 = points[i, 0]
        X1 = points[i, 1]
        X2 = points[i, 2]
        ns = 1
        sel[0] = best[i]
        for k in range(L):
            e2 = links[best[i], k]
            if e2 < 0:
                break
            sel[ns] = e2
            ns += 1
        dmin = np.inf
        for k in range(ns):
            e = sel[k]
            x = X0 - C[e, 0]
            y = X1 - C[e, 1]
            z = X2 - C[e, 2]
            px = A[e, 0, 0] * x + A[e, 0, 1] * y + A[e, 0, 2] * z
            py = A[e, 1, 0] * x + A[e, 1, 1] * y + A[e, 1, 2] * z
            pz = A[e, 2, 0] * x + A[e, 2, 1] * y + A[e, 2, 2] * z
            d, lx, ly, lz = d3_local(px, py, pz, H[e, 0], H[e, 1], H[e, 2], Rmin[e])
            de[k] = d
            # world gradient = A^T (local gradient)
            ge[k, 0] = A[e, 0, 0] * lx + A[e, 1, 0] * ly + A[e, 2, 0] * lz
            ge[k, 1] = A[e, 0, 1] * lx + A[e, 1, 1] * ly + A[e, 2, 1] * lz
            ge[k, 2] = A[e, 0, 2] * lx + A[e, 1, 2] * ly + A[e, 2, 2] * lz
            if d < dmin:
                dmin = d
        ssum = 0.0
        for k in range(ns):
            w = math.exp(-(de[k] - dmin) * inv_s)
            de[k] = w  # reuse as weight
            ssum += w
        d_out[i] = dmin - blend * math.log(ssum)
        g0 = 0.0
        g1 = 0.0
        g2 = 0.0
        for k in range(ns):
            w = de[k] / ssum
            de[k] = w
            g0 += w * ge[k, 0]
            g1 += w * ge[k, 1]
            g2 += w * ge[k, 2]
        g_out[i, 0] = g0
        g_out[i, 1] = g1
        g_out[i, 2] = g2
        if want_jac:
            for k in range(ns):
                e = sel[k]
                w = de[k]
                for q in range(Q):
                    a = ell_params[e, q]
                    if a < 0:
                        break
                    G[a, 0] += w * ge[k, 0]
                    G[a, 1] += w * ge[k, 1]
                    G[a, 2] += w * ge[k, 2]
            for a in range(P):
                Ga0 = G[a, 0]
                Ga1 = G[a, 1]
                Ga2 = G[a, 2]
                if Ga0 == 0.0 and Ga1 == 0.0 and Ga2 == 0.0:
                    continue
                # velocity v + w x X
                v0 = tw[a, 3] + tw[a, 1] * X2 - tw[a, 2] * X1
                v1 = tw[a, 4] + tw[a, 2] * X0 - tw[a, 0] * X2
                v2 = tw[a, 5] + tw[a, 0] * X1 - tw[a, 1] * X0
                J[i, a] = -(Ga0 * v0 + Ga1 * v1 + Ga2 * v2)
                G[a, 0] = 0.0
                G[a, 1] = 0.0
                G[a, 2] = 0.0
    return d_out, g_out, J, best
