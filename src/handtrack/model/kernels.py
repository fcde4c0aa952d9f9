"""numba kernels: forward kinematics, metaball distance and its Jacobian.

The pose's effect on the model is summarised, for each parameter ``a``, by a
*twist* ``(w_a, v_a)``: the world velocity of any point rigidly attached to a
bone moved by ``a`` is ``v_a + w_a x X``. Translations have ``w = 0``;
revolute joints ``w`` = the joint's world axis, ``v = -w x pivot``; the
global rotation vector's columns are those of the left Jacobian of SO(3).
A distance ``d(X)`` of a point to a shape moved by ``a`` then changes as
``-grad d . (v_a + w_a x X)``.

Two implementations of the metaball distance give the same numbers:
:func:`metaball`, the plain per-point reference, and :func:`metaball_fast`,
what :class:`~handtrack.model.hand_model.HandModel` runs: pass 1 finds each
point's closest ellipsoid in float32 (ellipsoid-major, vectorised; near ties
re-decided in float64), then the points are grouped by closest ellipsoid so
that pass 2 (float64 ``d3``, blend, gradient, Jacobian) runs over blocks of
points sharing one selection, vectorised. :mod:`.kernels_parallel` spreads
both passes over threads.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from handtrack.model.ellipsoid import d3_local, distance_local


@njit(cache=True, nogil=True)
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


@njit(cache=True, nogil=True)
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


@njit(cache=True, nogil=True)
def _add_twist(tw, a, w, p):
    """Adds to parameter ``a``'s twist the turn at angular velocity ``w`` about an
    axis through ``p``: ``(w, -w x p)``."""
    tw[a, 0] += w[0]
    tw[a, 1] += w[1]
    tw[a, 2] += w[2]
    tw[a, 3] += -(w[1] * p[2] - w[2] * p[1])
    tw[a, 4] += -(w[2] * p[0] - w[0] * p[2])
    tw[a, 5] += -(w[0] * p[1] - w[1] * p[0])


@njit(cache=True, nogil=True)
def _moved(out, base, M, q, o):
    """``out = base + M (q - o)``: the world position of rest point ``q`` on a bone
    turned by ``M`` whose rest point ``o`` sits at ``base``."""
    for i in range(3):
        out[i] = base[i]
        for j in range(3):
            out[i] += M[i, j] * (q[j] - o[j])


@njit(cache=True, nogil=True)
def forward(params, bone_parent, bone_origin, bone_dofs, dof_axis, mirror, bone_cup,
            cup_gain, cup_axis, cup_pivot):
    """Bone poses and parameter twists for one pose.

    A bone with ``bone_cup[b] = a >= 0`` first turns, with everything below
    it, by ``cup_gain[b] * params[a]`` about ``cup_axis[b]`` (rest frame)
    through ``cup_pivot[b]`` (rest position, a point of its parent), then by
    its own angles about its origin: parameter ``a``'s twist is the sum of
    both turns' (a coupled joint, the palm's cupping).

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
        _moved(cb[b], cb[p], M, bone_origin[b], bone_origin[p])
        a = bone_cup[b]
        if a >= 0:  # the coupled turn about the pivot, before the bone's own angles
            g = cup_gain[b]
            ax = cup_axis[b]
            pw = np.empty(3)
            _moved(pw, cb[p], M, cup_pivot[b], bone_origin[p])
            _add_twist(tw, a, (sgn * g) * (M @ ax), pw)
            M = M @ _rotation(ax[0], ax[1], ax[2], g * params[a])
            _moved(cb[b], pw, M, bone_origin[b], cup_pivot[b])
        for k in range(bone_dofs.shape[1]):
            a = bone_dofs[b, k]
            if a < 0:
                continue
            ax = dof_axis[a]
            # added: a cupping bone's own flexion carries its coupled turn's twist too
            _add_twist(tw, a, sgn * (M @ ax), cb[b])
            M = M @ _rotation(ax[0], ax[1], ax[2], params[a])
        Rb[b] = M
    return Rb, cb, tw


@njit(cache=True, nogil=True)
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


@njit(cache=True, nogil=True)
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


@njit(cache=True, inline="always")
def huber_row(d, c, s):
    """One row's square-root Huber residual and Jacobian factor, scaled by ``s``.

    ``(s sign(d) sqrt(rho(d)), s rho'(d) / (2 sqrt(rho(d))))`` with Huber's
    ``rho`` of scale ``c`` (``rho = d^2`` when ``c <= 0``), as
    :func:`handtrack.fit.energy.huber`.
    """
    ad = abs(d)
    if c > 0.0 and ad > c:
        q = math.sqrt(2.0 * c * ad - c * c)
        return s * (q if d > 0.0 else -q), s * c / q
    return s * d, s


@njit(cache=True, nogil=True)
def attached_normal(X, grad, d, bones, bone_params, tw, c, s, H, b, r_out):
    """Normal equations of residuals ``d`` of points fixed to bones, without their Jacobian.

    Row ``m`` is ``r = s sign(d) sqrt(rho(d))`` (Huber's ``rho`` of scale ``c``;
    ``r = s d`` when ``c <= 0``) with Jacobian ``s rho' / (2 sqrt(rho)) grad_m .
    dX_m/da``, where ``grad`` (M, 3) is ``d d / d X``; adds ``J^T J`` to ``H``
    (P, P) and ``J^T r`` to ``b`` (P,), writes ``r`` into ``r_out`` (M,).
    Each point adds only the parameters moving its bone (``bone_params``).
    """
    M = X.shape[0]
    Q = bone_params.shape[1]
    cols = np.empty(Q, dtype=np.int64)
    row = np.empty(Q)
    for m in range(M):
        rr, al = huber_row(d[m], c, s)
        r_out[m] = rr
        bb = bones[m]
        g0 = grad[m, 0] * al
        g1 = grad[m, 1] * al
        g2 = grad[m, 2] * al
        x0 = X[m, 0]
        x1 = X[m, 1]
        x2 = X[m, 2]
        k = 0
        for j in range(Q):
            a = bone_params[bb, j]
            if a < 0:
                break
            w0 = tw[a, 0]
            w1 = tw[a, 1]
            w2 = tw[a, 2]
            row[k] = (g0 * (tw[a, 3] + w1 * x2 - w2 * x1) + g1 * (tw[a, 4] + w2 * x0 - w0 * x2)
                      + g2 * (tw[a, 5] + w0 * x1 - w1 * x0))
            cols[k] = a
            k += 1
        for p in range(k):
            cp = cols[p]
            b[cp] += row[p] * rr
            for q2 in range(p, k):
                v = row[p] * row[q2]
                H[cp, cols[q2]] += v
                if q2 != p:
                    H[cols[q2], cp] += v


@njit(cache=True, nogil=True)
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


@njit(cache=True, fastmath=True, nogil=True)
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


@njit(cache=True, nogil=True)
def metaball(points, C, A, H, links, ell_params, tw, blend, want_jac, P, kind=0):
    """The metaball distance, its gradient and its Jacobian (report 3.2).

    ``d(X) = -s log sum_e exp(-d_e(X) / s)`` over the selected ellipsoids:
    the closest one (by ``d3``) and those linked to it by a bone; ``d_e`` the
    distance ``kind`` of :data:`handtrack.model.ellipsoid.DISTANCES`.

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
            d, lx, ly, lz = distance_local(px, py, pz, H[e, 0], H[e, 1], H[e, 2], Rmin[e],
                                           kind)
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


# ---------------------------------------------------------------------------
# The fast path (what HandModel uses): one call for the pose, one for the
# distance. ``metaball`` above stays as the plain reference implementation.
# ---------------------------------------------------------------------------

@njit(cache=True, nogil=True)
def pose_arrays(params, bone_parent, bone_origin, bone_dofs, dof_axis, mirror, bone_cup,
                cup_gain, cup_axis, cup_pivot, ell_bone, ell_center, ell_axes):
    """:func:`forward` and :func:`world_ellipsoids` in one call.

    Returns
    -------
    Rb (B, 3, 3), cb (B, 3), tw (P, 6), C (E, 3), A (E, 3, 3)
    """
    Rb, cb, tw = forward(params, bone_parent, bone_origin, bone_dofs, dof_axis, mirror,
                         bone_cup, cup_gain, cup_axis, cup_pivot)
    C, A = world_ellipsoids(ell_bone, ell_center, ell_axes, bone_origin, Rb, cb)
    return Rb, cb, tw, C, A


#: Two ellipsoids whose float32 ``d3`` are closer than this (mm, plus
#: ``TIE_REL`` times the distance) are told apart again in float64.
TIE_ABS = 2e-3
TIE_REL = 1e-5


@njit(cache=True, fastmath=True, nogil=True)
def _closest_f32(xs, ys, zs, M32, C32, R32, b1, b2, idx):
    """Pass 1 in float32, ellipsoid-major (vectorised over points).

    Keeps the best and second best ``d3`` and the best ellipsoid of every
    point. ``M32`` (E, 9) is ``diag(1/h) A`` row-major, ``C32`` (E, 3) the
    centres relative to the points' reference, ``R32`` (E,) the smallest half
    axes.
    """
    N = xs.shape[0]
    E = C32.shape[0]
    for i in range(N):
        b1[i] = np.float32(np.inf)
        b2[i] = np.float32(np.inf)
        idx[i] = 0
    one = np.float32(1.0)
    tiny = np.float32(1e-30)
    for e in range(E):
        m0 = M32[e, 0]
        m1 = M32[e, 1]
        m2 = M32[e, 2]
        m3 = M32[e, 3]
        m4 = M32[e, 4]
        m5 = M32[e, 5]
        m6 = M32[e, 6]
        m7 = M32[e, 7]
        m8 = M32[e, 8]
        c0 = C32[e, 0]
        c1 = C32[e, 1]
        c2 = C32[e, 2]
        r = R32[e]
        ee = np.int32(e)
        for i in range(N):
            x = xs[i] - c0
            y = ys[i] - c1
            z = zs[i] - c2
            ux = m0 * x + m1 * y + m2 * z
            uy = m3 * x + m4 * y + m5 * z
            uz = m6 * x + m7 * y + m8 * z
            q2 = max(ux * ux + uy * uy + uz * uz, tiny)
            q = math.sqrt(q2)
            n = math.sqrt(x * x + y * y + z * z)
            d = n - n / q if q >= one else (q - one) * r
            o1 = b1[i]
            b2[i] = min(b2[i], max(o1, d))
            better = d < o1
            b1[i] = d if better else o1
            idx[i] = ee if better else idx[i]


@njit(cache=True, nogil=True)
def _d3_world(X0, X1, X2, C, A, H, Rmin, e):
    """``d3`` of ellipsoid ``e`` at a world point and its world gradient (float64)."""
    x = X0 - C[e, 0]
    y = X1 - C[e, 1]
    z = X2 - C[e, 2]
    px = A[e, 0, 0] * x + A[e, 0, 1] * y + A[e, 0, 2] * z
    py = A[e, 1, 0] * x + A[e, 1, 1] * y + A[e, 1, 2] * z
    pz = A[e, 2, 0] * x + A[e, 2, 1] * y + A[e, 2, 2] * z
    d, lx, ly, lz = d3_local(px, py, pz, H[e, 0], H[e, 1], H[e, 2], Rmin[e])
    gx = A[e, 0, 0] * lx + A[e, 1, 0] * ly + A[e, 2, 0] * lz
    gy = A[e, 0, 1] * lx + A[e, 1, 1] * ly + A[e, 2, 1] * lz
    gz = A[e, 0, 2] * lx + A[e, 1, 2] * ly + A[e, 2, 2] * lz
    return d, gx, gy, gz


@njit(cache=True, nogil=True)
def _d3_world_value(X0, X1, X2, C, A, H, Rmin, e):
    """``d3`` of ellipsoid ``e`` at a world point, float64, exactly as in :func:`_closest`."""
    x = X0 - C[e, 0]
    y = X1 - C[e, 1]
    z = X2 - C[e, 2]
    px = A[e, 0, 0] * x + A[e, 0, 1] * y + A[e, 0, 2] * z
    py = A[e, 1, 0] * x + A[e, 1, 1] * y + A[e, 1, 2] * z
    pz = A[e, 2, 0] * x + A[e, 2, 1] * y + A[e, 2, 2] * z
    d, _, _, _ = d3_local(px, py, pz, H[e, 0], H[e, 1], H[e, 2], Rmin[e])
    return d


#: Points per block of pass 1.
BLOCK1 = 1024


@njit(cache=True, nogil=True)
def _closest_setup(C, A, H):
    """float32 constants of pass 1: ``diag(1/h) A`` (E, 9), centres - C[0] (E, 3), min axes."""
    E = C.shape[0]
    M32 = np.empty((E, 9), dtype=np.float32)
    C32 = np.empty((E, 3), dtype=np.float32)
    R32 = np.empty(E, dtype=np.float32)
    Rmin = np.empty(E)
    for e in range(E):
        Rmin[e] = min(H[e, 0], min(H[e, 1], H[e, 2]))
        for j in range(3):
            for k in range(3):
                M32[e, 3 * j + k] = A[e, j, k] / H[e, j]
            C32[e, j] = C[e, j] - C[0, j]
        R32[e] = Rmin[e]
    return M32, C32, R32, Rmin


@njit(cache=True, nogil=True)
def _closest_block(points, i0, m, C, A, H, Rmin, M32, C32, R32, best, xs, ys, zs, b1, b2,
                   idx):
    """Pass 1 for ``points[i0:i0 + m]``: float32 over all ellipsoids, float64 on near ties."""
    E = C.shape[0]
    r0 = C[0, 0]
    r1 = C[0, 1]
    r2 = C[0, 2]
    for t in range(m):
        xs[t] = points[i0 + t, 0] - r0
        ys[t] = points[i0 + t, 1] - r1
        zs[t] = points[i0 + t, 2] - r2
    _closest_f32(xs[:m], ys[:m], zs[:m], M32, C32, R32, b1[:m], b2[:m], idx[:m])
    for t in range(m):
        g1 = np.float64(b1[t])
        if np.float64(b2[t]) - g1 > TIE_ABS + TIE_REL * abs(g1):
            best[i0 + t] = idx[t]
            continue
        # a near tie: decide in float64 (the lowest index wins an exact tie)
        X0 = points[i0 + t, 0]
        X1 = points[i0 + t, 1]
        X2 = points[i0 + t, 2]
        dbest = np.inf
        eb = 0
        for e in range(E):
            d = _d3_world_value(X0, X1, X2, C, A, H, Rmin, e)
            if d < dbest:
                dbest = d
                eb = e
        best[i0 + t] = eb


@njit(cache=True, nogil=True)
def closest_ellipsoid(points, C, A, H, best):
    """Index of the closest ellipsoid (by float64 ``d3``) of every point, into ``best`` (N,).

    A float32 pass over all ellipsoids, then a float64 pass over every
    ellipsoid for the points whose two best float32 values are within
    ``TIE_ABS + TIE_REL |d|`` of each other, far more than the float32
    error; so the result is the float64 argmin (ties: the lowest index).
    """
    N = points.shape[0]
    E = C.shape[0]
    if E == 1:
        for i in range(N):
            best[i] = 0
        return
    M32, C32, R32, Rmin = _closest_setup(C, A, H)
    xs = np.empty(BLOCK1, dtype=np.float32)
    ys = np.empty(BLOCK1, dtype=np.float32)
    zs = np.empty(BLOCK1, dtype=np.float32)
    b1 = np.empty(BLOCK1, dtype=np.float32)
    b2 = np.empty(BLOCK1, dtype=np.float32)
    idx = np.empty(BLOCK1, dtype=np.int32)
    for i0 in range(0, N, BLOCK1):
        m = min(BLOCK1, N - i0)
        _closest_block(points, i0, m, C, A, H, Rmin, M32, C32, R32, best, xs, ys, zs, b1, b2,
                       idx)


@njit(cache=True, nogil=True)
def bone_chains(ell_bone, bone_parent):
    """For each ellipsoid, its bone and the bone's ancestors below the root, (E, D) (-1 pads)."""
    E = ell_bone.shape[0]
    B = bone_parent.shape[0]
    depth = np.zeros(B, dtype=np.int64)
    for b in range(1, B):
        depth[b] = depth[bone_parent[b]] + 1
    D = max(1, depth.max())
    out = np.full((E, D), -1, dtype=np.int64)
    for e in range(E):
        b = ell_bone[e]
        k = 0
        while b > 0:
            out[e, k] = b
            k += 1
            b = bone_parent[b]
    return out


#: Points per block of pass 2 (its scratch stays in the L1/L2 cache).
BLOCK = 256
#: ``exp(-x)`` is taken as 0 past this: ``e^-39 < 2^-56``, below the rounding of a sum
#: that holds the closest ellipsoid's term 1.
EXP_CUTOFF = 39.0


@njit(cache=True, fastmath=True, inline="always")
def exp_neg(x):
    """``exp(-x)`` for ``x >= 0`` (0 past :data:`EXP_CUTOFF`), branch-free, to 1 ulp.

    ``x = k ln2 + r`` with ``|r| <= ln2 / 2``, ``exp(-r)`` by its degree-13
    Taylor polynomial (remainder < 5e-18), ``2^-k`` by six exact selects.
    Vectorises (``math.exp`` does not here); ``exp_neg(0) == 1`` exactly.
    """
    xc = min(x, EXP_CUTOFF)
    kf = math.floor(xc * 1.4426950408889634 + 0.5)
    r = (kf * 6.93147180369123816490e-01 - xc) + kf * 1.90821492927058770002e-10
    p = 1.0 / 6227020800.0
    p = p * r + 1.0 / 479001600.0
    p = p * r + 1.0 / 39916800.0
    p = p * r + 1.0 / 3628800.0
    p = p * r + 1.0 / 362880.0
    p = p * r + 1.0 / 40320.0
    p = p * r + 1.0 / 5040.0
    p = p * r + 1.0 / 720.0
    p = p * r + 1.0 / 120.0
    p = p * r + 1.0 / 24.0
    p = p * r + 1.0 / 6.0
    p = p * r + 0.5
    p = p * r + 1.0
    p = p * r + 1.0
    t = kf
    c = t >= 32.0
    p = p * (2.3283064365386963e-10 if c else 1.0)
    t = t - (32.0 if c else 0.0)
    c = t >= 16.0
    p = p * (1.52587890625e-05 if c else 1.0)
    t = t - (16.0 if c else 0.0)
    c = t >= 8.0
    p = p * (0.00390625 if c else 1.0)
    t = t - (8.0 if c else 0.0)
    c = t >= 4.0
    p = p * (0.0625 if c else 1.0)
    t = t - (4.0 if c else 0.0)
    c = t >= 2.0
    p = p * (0.25 if c else 1.0)
    t = t - (2.0 if c else 0.0)
    c = t >= 1.0
    p = p * (0.5 if c else 1.0)
    return p if x <= EXP_CUTOFF else 0.0


@njit(cache=True, fastmath=True, inline="always")
def log_small(x):
    """``log(x)`` for ``1 <= x <= 45``, branch-free, to 2 ulp (vectorises).

    ``x = 2^k m`` with ``m`` in ``[1/sqrt 2, sqrt 2]`` by three exact
    selects, then ``log m = 2 atanh z``, ``z = (m - 1) / (m + 1)``,
    ``|z| <= 0.172``, by its series to ``z^23`` (remainder < 1e-19).
    """
    m = x
    k = 0.0
    c = m > 11.313708498984761
    m = m * (0.0625 if c else 1.0)
    k = k + (4.0 if c else 0.0)
    c = m > 2.8284271247461903
    m = m * (0.25 if c else 1.0)
    k = k + (2.0 if c else 0.0)
    c = m > 1.4142135623730951
    m = m * (0.5 if c else 1.0)
    k = k + (1.0 if c else 0.0)
    z = (m - 1.0) / (m + 1.0)
    z2 = z * z
    p = 1.0 / 23.0
    p = p * z2 + 1.0 / 21.0
    p = p * z2 + 1.0 / 19.0
    p = p * z2 + 1.0 / 17.0
    p = p * z2 + 1.0 / 15.0
    p = p * z2 + 1.0 / 13.0
    p = p * z2 + 1.0 / 11.0
    p = p * z2 + 1.0 / 9.0
    p = p * z2 + 1.0 / 7.0
    p = p * z2 + 1.0 / 5.0
    p = p * z2 + 1.0 / 3.0
    p = p * z2 + 1.0
    return (k * 6.93147180369123816490e-01 + 2.0 * z * p) + k * 1.90821492927058770002e-10


@njit(cache=True, nogil=True)
def metaball_prepare(links, chains, bone_dofs, P):
    """Per closest ellipsoid: its selection, the bones it moves and the Jacobian's layout.

    Returns
    -------
    sel : (E, S) the selection (closest first, then its links; -1 pads)
    nsel : (E,)
    tb : (E, T) the bones the selection's ellipsoids hang from (below the root; -1 pads)
    tb_slots : (E, T, S) for each of those bones, which selection slots hang from it
        (1) or not (0)
    zero_cols : (E, P) the parameters that move no selected ellipsoid (-1 pads)
    """
    E = links.shape[0]
    L = links.shape[1]
    S = L + 1
    B = bone_dofs.shape[0]
    D = chains.shape[1]
    sel = np.full((E, S), -1, dtype=np.int64)
    nsel = np.zeros(E, dtype=np.int64)
    tb = np.full((E, B), -1, dtype=np.int64)
    tb_slots = np.zeros((E, B, S), dtype=np.int64)
    zero_cols = np.full((E, P), -1, dtype=np.int64)
    for g in range(E):
        sel[g, 0] = g
        ns = 1
        for k in range(L):
            if links[g, k] < 0:
                break
            sel[g, ns] = links[g, k]
            ns += 1
        nsel[g] = ns
        used = np.zeros(P, dtype=np.bool_)
        for a in range(min(6, P)):
            used[a] = True
        nt = 0
        slot_of = np.full(B, -1, dtype=np.int64)
        for k in range(ns):
            e = sel[g, k]
            for j in range(D):
                b = chains[e, j]
                if b < 0:
                    break
                if slot_of[b] < 0:
                    slot_of[b] = nt
                    tb[g, nt] = b
                    nt += 1
                    for m in range(bone_dofs.shape[1]):
                        if bone_dofs[b, m] >= 0:
                            used[bone_dofs[b, m]] = True
                tb_slots[g, slot_of[b], k] = 1
        nz = 0
        for a in range(P):
            if not used[a]:
                zero_cols[g, nz] = a
                nz += 1
    return sel, nsel, tb, tb_slots, zero_cols


@njit(cache=True, fastmath=True, nogil=True)
def _metaball_block(points, order, j0, m, g, C, A, IH, IH2, Rmin, sel, nsel, tb, tb_slots,
                    zero_cols, bone_dofs, tw, blend, mode, d_out, g_out, J, normal,
                    xs, ys, zs, DE, GX, GY, GZ, W, DM, SS, GB, JB, cols, kind):
    """Pass 2 for the points ``order[j0:j0 + m]``, all closest to ellipsoid ``g``.

    ``mode`` 0: distance, 1: and its gradient, 2: and the Jacobian, 3: and,
    instead of the Jacobian, its normal equations: ``normal = (c, s, H, b,
    r)`` gets ``H += J'^T J'``, ``b += J'^T r'`` and ``r = r'`` for the rows
    ``r' = s sign(d) sqrt(rho(d))``, ``J' = s rho'(d) / (2 sqrt(rho)) J`` (Huber's
    ``rho`` of scale ``c``; plain squares when ``c <= 0``), without writing
    ``J``. The scratch arrays hold one block (columns ``0..m``).
    """
    for t in range(m):
        i = order[j0 + t]
        xs[t] = points[i, 0]
        ys[t] = points[i, 1]
        zs[t] = points[i, 2]
    ns = nsel[g]
    for k in range(ns):
        e = sel[g, k]
        c0 = C[e, 0]
        c1 = C[e, 1]
        c2 = C[e, 2]
        a00 = A[e, 0, 0]
        a01 = A[e, 0, 1]
        a02 = A[e, 0, 2]
        a10 = A[e, 1, 0]
        a11 = A[e, 1, 1]
        a12 = A[e, 1, 2]
        a20 = A[e, 2, 0]
        a21 = A[e, 2, 1]
        a22 = A[e, 2, 2]
        ih0 = IH[e, 0]
        ih1 = IH[e, 1]
        ih2 = IH[e, 2]
        jh0 = IH2[e, 0]
        jh1 = IH2[e, 1]
        jh2 = IH2[e, 2]
        r = Rmin[e]
        # one loop per distance: the branch stays out of the vectorised loop
        if kind == 0:  # d3: outside n (1 - 1/q), inside (q - 1) r
            for t in range(m):
                x = xs[t] - c0
                y = ys[t] - c1
                z = zs[t] - c2
                px = a00 * x + a01 * y + a02 * z
                py = a10 * x + a11 * y + a12 * z
                pz = a20 * x + a21 * y + a22 * z
                ux = px * ih0
                uy = py * ih1
                uz = pz * ih2
                q = math.sqrt(ux * ux + uy * uy + uz * uz)
                # every quantity stays finite in every branch (no inf / nan)
                no = math.sqrt(max(px * px + py * py + pz * pz, 1e-300))
                outside = q >= 1.0
                iqo = 1.0 / max(q, 1.0)
                fo = 1.0 - iqo
                d = no * fo if outside else (q - 1.0) * r
                DE[k, t] = d
                if mode == 0:
                    continue
                # local gradient: outside p f / n + n / q^3 (p / h^2), inside r / q (p / h^2)
                sa = fo / no if outside else 0.0
                sb = no * iqo * iqo * iqo if outside else r / max(q, 1e-12)
                sb = sb if q >= 1e-12 else 0.0
                lx = px * sa + sb * px * jh0
                ly = py * sa + sb * py * jh1
                lz = pz * sa + sb * pz * jh2
                GX[k, t] = a00 * lx + a10 * ly + a20 * lz
                GY[k, t] = a01 * lx + a11 * ly + a21 * lz
                GZ[k, t] = a02 * lx + a12 * ly + a22 * lz
        elif kind == 1:  # radial: n (1 - 1/q) on both sides, -n/q at the centre
            for t in range(m):
                x = xs[t] - c0
                y = ys[t] - c1
                z = zs[t] - c2
                px = a00 * x + a01 * y + a02 * z
                py = a10 * x + a11 * y + a12 * z
                pz = a20 * x + a21 * y + a22 * z
                ux = px * ih0
                uy = py * ih1
                uz = pz * ih2
                q = math.sqrt(ux * ux + uy * uy + uz * uz)
                # every quantity stays finite in every branch (no inf / nan)
                no = math.sqrt(max(px * px + py * py + pz * pz, 1e-300))
                qc = max(q, 1e-3)
                iq = 1.0 / qc
                d = no - no / q if q >= 1e-12 else -r
                DE[k, t] = d
                if mode == 0:
                    continue
                sa = (1.0 - iq) / no
                sb = no * iq * iq * iq
                lx = px * sa + sb * px * jh0
                ly = py * sa + sb * py * jh1
                lz = pz * sa + sb * pz * jh2
                GX[k, t] = a00 * lx + a10 * ly + a20 * lz
                GY[k, t] = a01 * lx + a11 * ly + a21 * lz
                GZ[k, t] = a02 * lx + a12 * ly + a22 * lz
        else:  # sampson: q (q - 1) / |p / h^2|
            for t in range(m):
                x = xs[t] - c0
                y = ys[t] - c1
                z = zs[t] - c2
                px = a00 * x + a01 * y + a02 * z
                py = a10 * x + a11 * y + a12 * z
                pz = a20 * x + a21 * y + a22 * z
                ux = px * ih0
                uy = py * ih1
                uz = pz * ih2
                q = math.sqrt(ux * ux + uy * uy + uz * uz)
                wx = px * jh0
                wy = py * jh1
                wz = pz * jh2
                wn = math.sqrt(wx * wx + wy * wy + wz * wz)
                # one division (d3's loop has three), by a max with a constant: numba
                # checks a denominator it cannot prove nonzero for ZeroDivisionError,
                # and that branch kept this loop from vectorising (it cost 0.3 ms a
                # 5000-point evaluation). With qc = max(q, 1e-3), inv = 1 / (qc |w|):
                # 1 / |w| = qc inv, (2 qc - 1) / (qc |w|) = (2 qc - 1) inv.
                qc = max(q, 1e-3)
                inv = 1.0 / max(qc * wn, 1e-15)
                iw = qc * inv
                d = q * (q - 1.0) * iw if q >= 1e-12 else -r
                DE[k, t] = d
                if mode == 0:
                    continue
                # grad: (2q - 1) / (q |w|) w - q (q - 1) / |w|^3 (w / h^2), w = p / h^2
                sb = (2.0 * qc - 1.0) * inv
                sc = -qc * (qc - 1.0) * iw * iw * iw
                lx = wx * (sb + sc * jh0)
                ly = wy * (sb + sc * jh1)
                lz = wz * (sb + sc * jh2)
                GX[k, t] = a00 * lx + a10 * ly + a20 * lz
                GY[k, t] = a01 * lx + a11 * ly + a21 * lz
                GZ[k, t] = a02 * lx + a12 * ly + a22 * lz
    # the blend: d = dmin - s log sum exp(-(d_k - dmin) / s)
    for t in range(m):
        DM[t] = DE[0, t]
        SS[t] = 1.0
    for k in range(1, ns):
        for t in range(m):
            DM[t] = min(DM[t], DE[k, t])
    inv_s = 1.0 / blend
    for k in range(ns):
        for t in range(m):
            W[k, t] = exp_neg((DE[k, t] - DM[t]) * inv_s)
    for t in range(m):
        SS[t] = W[0, t]
    for k in range(1, ns):
        for t in range(m):
            SS[t] += W[k, t]
    if ns <= 45:
        for t in range(m):
            d_out[order[j0 + t]] = DM[t] - blend * log_small(SS[t])
    else:
        for t in range(m):
            d_out[order[j0 + t]] = DM[t] - blend * math.log(SS[t])
    if mode == 0:
        return
    for t in range(m):
        SS[t] = 1.0 / SS[t]
    for k in range(ns):
        for t in range(m):
            W[k, t] *= SS[t]
    for t in range(m):
        GB[0, t] = 0.0
        GB[1, t] = 0.0
        GB[2, t] = 0.0
    for k in range(ns):
        for t in range(m):
            w = W[k, t]
            GB[0, t] += w * GX[k, t]
            GB[1, t] += w * GY[k, t]
            GB[2, t] += w * GZ[k, t]
    for t in range(m):
        g0 = GB[0, t]
        g1 = GB[1, t]
        g2 = GB[2, t]
        i = order[j0 + t]
        if mode != 3:
            g_out[i, 0] = g0
            g_out[i, 1] = g1
            g_out[i, 2] = g2
        if mode >= 2:
            # translations, then the global rotation: -(w . (X x g) + v . g)
            JB[0, t] = -g0
            JB[1, t] = -g1
            JB[2, t] = -g2
            X0 = xs[t]
            X1 = ys[t]
            X2 = zs[t]
            c0 = X1 * g2 - X2 * g1
            c1 = X2 * g0 - X0 * g2
            c2 = X0 * g1 - X1 * g0
            for a in range(3, 6):
                JB[a, t] = -(tw[a, 0] * c0 + tw[a, 1] * c1 + tw[a, 2] * c2
                             + tw[a, 3] * g0 + tw[a, 4] * g1 + tw[a, 5] * g2)
            if mode == 2:  # into J's row, the columns moving no selected ellipsoid zeroed
                for a in range(6):
                    J[i, a] = JB[a, t]
                for z in range(zero_cols.shape[1]):
                    a = zero_cols[g, z]
                    if a < 0:
                        break
                    J[i, a] = 0.0
    if mode < 2:
        return
    nc = 6
    for a in range(6):
        cols[a] = a
    # every bone the selection hangs from: G_b = sum of its slots' weighted gradients
    for u in range(tb.shape[1]):
        b = tb[g, u]
        if b < 0:
            break
        for t in range(m):
            GB[0, t] = 0.0
            GB[1, t] = 0.0
            GB[2, t] = 0.0
        for k in range(ns):
            if tb_slots[g, u, k] == 0:
                continue
            for t in range(m):
                w = W[k, t]
                GB[0, t] += w * GX[k, t]
                GB[1, t] += w * GY[k, t]
                GB[2, t] += w * GZ[k, t]
        for jd in range(bone_dofs.shape[1]):
            a = bone_dofs[b, jd]
            if a < 0:
                continue
            w0 = tw[a, 0]
            w1 = tw[a, 1]
            w2 = tw[a, 2]
            v0 = tw[a, 3]
            v1 = tw[a, 4]
            v2 = tw[a, 5]
            col = DM if mode == 2 else JB[nc]  # mode 3: straight into the block's rows
            for t in range(m):
                G0 = GB[0, t]
                G1 = GB[1, t]
                G2 = GB[2, t]
                X0 = xs[t]
                X1 = ys[t]
                X2 = zs[t]
                col[t] = -(w0 * (X1 * G2 - X2 * G1) + w1 * (X2 * G0 - X0 * G2)
                           + w2 * (X0 * G1 - X1 * G0) + v0 * G0 + v1 * G1 + v2 * G2)
            if mode == 2:
                for t in range(m):
                    J[order[j0 + t], a] = DM[t]
            else:
                cols[nc] = a
                nc += 1
    if mode == 3:
        _accumulate_normal(order, j0, m, d_out, normal, JB, cols, nc, DM, SS)


@njit(cache=True, fastmath=True, nogil=True)
def _accumulate_normal(order, j0, m, d_out, normal, JB, cols, nc, AL, RR):
    """Add one block's rows (``JB[:nc, :m]``, columns ``cols``) to the normal equations."""
    c, s, H, b, r_out = normal
    for t in range(m):
        i = order[j0 + t]
        RR[t], AL[t] = huber_row(d_out[i], c, s)
        r_out[i] = RR[t]
    for p in range(nc):
        for t in range(m):
            JB[p, t] *= AL[t]
    # rows two at a time: each pass over the block feeds two sums per load of row q
    p = 0
    while p < nc:
        c0 = cols[p]
        if p + 1 == nc:
            a00 = 0.0
            b0 = 0.0
            for t in range(m):
                x = JB[p, t]
                a00 += x * x
                b0 += x * RR[t]
            H[c0, c0] += a00
            b[c0] += b0
            break
        c1 = cols[p + 1]
        a00 = 0.0
        a01 = 0.0
        a11 = 0.0
        b0 = 0.0
        b1 = 0.0
        for t in range(m):
            x = JB[p, t]
            y = JB[p + 1, t]
            rr = RR[t]
            a00 += x * x
            a01 += x * y
            a11 += y * y
            b0 += x * rr
            b1 += y * rr
        H[c0, c0] += a00
        H[c0, c1] += a01
        H[c1, c0] += a01
        H[c1, c1] += a11
        b[c0] += b0
        b[c1] += b1
        for q in range(p + 2, nc):
            cq = cols[q]
            s0 = 0.0
            s1 = 0.0
            for t in range(m):
                z = JB[q, t]
                s0 += JB[p, t] * z
                s1 += JB[p + 1, t] * z
            H[c0, cq] += s0
            H[cq, c0] += s0
            H[c1, cq] += s1
            H[cq, c1] += s1
        p += 2


@njit(cache=True, nogil=True)
def group_points(best, E):
    """Points sorted by closest ellipsoid: ``order`` (N,), group starts ``start`` (E + 1,)."""
    N = best.shape[0]
    start = np.zeros(E + 1, dtype=np.int64)
    for i in range(N):
        start[best[i] + 1] += 1
    for e in range(E):
        start[e + 1] += start[e]
    fill = start[:E].copy()
    order = np.empty(N, dtype=np.int64)
    for i in range(N):
        e = best[i]
        order[fill[e]] = i
        fill[e] += 1
    return order, start


@njit(cache=True, nogil=True)
def _scaled_axes(H):
    E = H.shape[0]
    IH = np.empty((E, 3))
    IH2 = np.empty((E, 3))
    Rmin = np.empty(E)
    for e in range(E):
        Rmin[e] = min(H[e, 0], min(H[e, 1], H[e, 2]))
        for j in range(3):
            IH[e, j] = 1.0 / H[e, j]
            IH2[e, j] = IH[e, j] * IH[e, j]
    return IH, IH2, Rmin



@njit(cache=True, nogil=True)
def block_scratch(S, P):
    """Scratch arrays of one block of :func:`_metaball_block`.

    ``S`` selected ellipsoids at most, ``P`` parameters (the block's rows of
    the Jacobian, mode 3).
    """
    return (np.empty(BLOCK), np.empty(BLOCK), np.empty(BLOCK), np.empty((S, BLOCK)),
            np.empty((S, BLOCK)), np.empty((S, BLOCK)), np.empty((S, BLOCK)),
            np.empty((S, BLOCK)), np.empty(BLOCK), np.empty(BLOCK), np.empty((3, BLOCK)),
            np.empty((P, BLOCK)), np.empty(P, dtype=np.int64))

@njit(cache=True, nogil=True)
def metaball_fast(points, C, A, H, prep, bone_dofs, tw, blend, mode, best, d_out, g_out, J,
                  normal, kind):
    """The metaball distance (report 3.2), same values as :func:`metaball`, one core.

    Parameters
    ----------
    points : (N, 3)
    C, A, H : the world ellipsoids (centres, world->local rotations, half axes)
    prep : the tuple of :func:`metaball_prepare`
    bone_dofs, tw, blend : the model's bones' parameters, the twists, the blend scale
    mode : int
        0: distance; 1: and its gradient; 2: and the Jacobian; 3: and the
        normal equations of the Jacobian (see :func:`_metaball_block`).
    best, d_out, g_out, J : outputs (N,), (N,), (N, 3), (N, P); ``g_out``
        and ``J`` are only written when ``mode`` asks for them.
    normal : tuple (c, s, H (P, P), b (P,), r (N,))
        Mode 3: Huber scale (<= 0: none), row scale, the normal equations
        (added to) and the scaled (robust) rows (written).
    kind : int
        The ellipsoid distance of :data:`handtrack.model.ellipsoid.DISTANCES`
        (0 ``d3``); the closest ellipsoid is chosen by ``d3`` in every case.
    """
    sel, nsel, tb, tb_slots, zero_cols = prep
    E = C.shape[0]
    closest_ellipsoid(points, C, A, H, best)
    order, start = group_points(best, E)
    IH, IH2, Rmin = _scaled_axes(H)
    xs, ys, zs, DE, GX, GY, GZ, W, DM, SS, GB, JB, cols = block_scratch(sel.shape[1],
                                                                         tw.shape[0])
    for g in range(E):
        for j0 in range(start[g], start[g + 1], BLOCK):
            m = min(BLOCK, start[g + 1] - j0)
            _metaball_block(points, order, j0, m, g, C, A, IH, IH2, Rmin, sel, nsel, tb,
                            tb_slots, zero_cols, bone_dofs, tw, blend, mode, d_out, g_out, J,
                            normal, xs, ys, zs, DE, GX, GY, GZ, W, DM, SS, GB, JB, cols, kind)
