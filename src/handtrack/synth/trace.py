"""numba kernels of the synthetic scene: signed distance, sphere tracing, shading.

The scene is the hand (tapered capsules blended with a rounded palm slab)
and the forearm's sleeve (a tapered cylinder, another material).
:func:`trace_rays` sphere-traces each ray against the primitives whose
bounding capsule it crosses and shades what it hits (Lambertian, a
directional light plus ambient light).

Materials: :data:`MAT_NONE` (nothing), :data:`MAT_HAND`, :data:`MAT_SLEEVE`,
:data:`MAT_WALL`.

Arrays (built by :mod:`handtrack.synth.scene`):

``caps`` (C, 12)
    Tapered capsules ("round cones"): ``a`` (3), ``b - a`` (3), radius at
    ``a``, radius at ``b``, then the constants ``|b - a|^2``, ``r_a - r_b``,
    ``|b - a|^2 - (r_a - r_b)^2`` and ``1 / |b - a|^2``.
``cap_group`` (C,)
    Group of each capsule (ascending): the capsules of a group (a finger
    chain, the wrist) are blended among themselves with ``chain_k``, and
    with the palm with ``group_k[g]``.
``cap_bone`` (C,)
    Bone of each capsule, for the texture's rest-frame coordinates.
``xf`` (B, 12)
    World -> rest frame of each bone: ``x = M X + o`` with ``M`` the first 9
    (row major) and ``o`` the last 3.
``poly``, ``poly_n`` (V, 2)
    The palm's convex polygon (counter-clockwise) in the palm bone's rest
    frame (x, y), and its edges' outward normals; the palm slab is the set
    within ``palm_r`` of the polygon placed at rest height ``palm_z0``.
``sleeve`` (1, 12)
    The sleeve's capsule (same layout as ``caps``), in the palm bone's frame
    for its texture.
``bounds`` (C + 2, 7)
    Bounding capsules (two ends, radius) of the capsules, the palm (a sphere:
    both ends equal) and the sleeve, padded by the blend.

The wall is not traced here: a camera that does not move sees the same wall
in every frame, so :mod:`handtrack.synth.views` computes it once per view.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

MAT_NONE = 0
MAT_HAND = 1
MAT_SLEEVE = 2
MAT_WALL = 3

_BIG = 1e9


@njit(cache=True, fastmath=True, inline="always")
def _smin(a, b, k):
    """Polynomial smooth minimum of ``a`` and ``b`` with blend width ``k`` (mm)."""
    h = k - abs(a - b)
    if h <= 0.0:
        return min(a, b)
    h /= k
    return min(a, b) - h * h * k * 0.25


@njit(cache=True, fastmath=True, inline="always")
def round_cone(px, py, pz, caps, i):
    """Exact signed distance to the tapered capsule ``caps[i]`` (Quilez's round cone)."""
    pax = px - caps[i, 0]
    pay = py - caps[i, 1]
    paz = pz - caps[i, 2]
    bax = caps[i, 3]
    bay = caps[i, 4]
    baz = caps[i, 5]
    l2 = caps[i, 8]
    rr = caps[i, 9]
    a2 = caps[i, 10]
    il2 = caps[i, 11]
    y = pax * bax + pay * bay + paz * baz
    z = y - l2
    qx = pax * l2 - bax * y
    qy = pay * l2 - bay * y
    qz = paz * l2 - baz * y
    x2 = qx * qx + qy * qy + qz * qz
    y2 = y * y * l2
    z2 = z * z * l2
    k = rr * rr * x2
    if rr < 0.0:
        k = -k
    sz = 1.0 if z > 0.0 else (-1.0 if z < 0.0 else 0.0)
    sy = 1.0 if y > 0.0 else (-1.0 if y < 0.0 else 0.0)
    if sz * a2 * z2 > k:
        return math.sqrt(x2 + z2) * il2 - caps[i, 7]
    if sy * a2 * y2 < k:
        return math.sqrt(x2 + y2) * il2 - caps[i, 6]
    return (math.sqrt(x2 * a2 * il2) + y * rr) * il2 - caps[i, 6]


@njit(cache=True, fastmath=True, inline="always")
def palm_distance(px, py, pz, xf, poly, poly_n, palm_r, palm_z0):
    """Signed distance to the palm slab (a convex polygon thickened by ``palm_r``).

    ``xf[0]`` maps the world to the palm bone's rest frame.
    """
    lx = xf[0, 0] * px + xf[0, 1] * py + xf[0, 2] * pz + xf[0, 9]
    ly = xf[0, 3] * px + xf[0, 4] * py + xf[0, 5] * pz + xf[0, 10]
    lz = xf[0, 6] * px + xf[0, 7] * py + xf[0, 8] * pz + xf[0, 11] - palm_z0
    V = poly.shape[0]
    sd = -_BIG
    for e in range(V):
        s = poly_n[e, 0] * (lx - poly[e, 0]) + poly_n[e, 1] * (ly - poly[e, 1])
        if s > sd:
            sd = s
    d2 = 0.0
    if sd > 0.0:
        best = _BIG
        for e in range(V):
            ax = poly[e, 0]
            ay = poly[e, 1]
            f = e + 1 if e + 1 < V else 0
            ex = poly[f, 0] - ax
            ey = poly[f, 1] - ay
            wx = lx - ax
            wy = ly - ay
            t = (wx * ex + wy * ey) / (ex * ex + ey * ey)
            t = min(max(t, 0.0), 1.0)
            dx = wx - t * ex
            dy = wy - t * ey
            dd = dx * dx + dy * dy
            if dd < best:
                best = dd
        d2 = best
    return math.sqrt(d2 + lz * lz) - palm_r


# Inlining (numba's ``inline="always"``): the small primitives are inlined;
# scene_distance is not (inlining it into the tracing loop halves the run time
# but triples numba's compile time, ~20 s on a loaded 2-core machine).
@njit(cache=True, fastmath=True)
def scene_distance(px, py, pz, ids, n, caps, cap_group, group_k, chain_k, xf, poly, poly_n,
                   palm_r, palm_z0, sleeve):
    """Distances to the hand and to the sleeve at a point, and the closest hand part.

    Only the primitives ``ids[:n]`` are evaluated (ascending: capsules
    ``0..C-1``, then the palm ``C``, then the sleeve ``C + 1``); the others
    count as far away.

    Returns
    -------
    d_hand, d_sleeve : float
        Signed distances (mm), ``_BIG`` when no primitive of it is evaluated.
    part : int
        The capsule (``0..C-1``) or the palm (``C``) closest to the point, -1
        when none is evaluated.
    """
    C = caps.shape[0]
    nc = n
    has_sleeve = False
    has_palm = False
    if nc > 0 and ids[nc - 1] == C + 1:
        has_sleeve = True
        nc -= 1
    if nc > 0 and ids[nc - 1] == C:
        has_palm = True
        nc -= 1
    p = _BIG
    part = -1
    best = _BIG
    if has_palm:
        p = palm_distance(px, py, pz, xf, poly, poly_n, palm_r, palm_z0)
        best = p
        part = C
    hand = _BIG
    f = _BIG
    g_cur = -1
    for q in range(nc):
        c = ids[q]
        g = cap_group[c]
        if g != g_cur:
            if g_cur >= 0:
                hand = min(hand, _smin(p, f, group_k[g_cur]))
            f = _BIG
            g_cur = g
        dc = round_cone(px, py, pz, caps, c)
        if dc < best:
            best = dc
            part = c
        f = _smin(f, dc, chain_k)
    if g_cur >= 0:
        hand = min(hand, _smin(p, f, group_k[g_cur]))
    if hand >= _BIG:
        hand = p
    s = _BIG
    if has_sleeve:
        s = round_cone(px, py, pz, sleeve, 0)
    return hand, s, part


@njit(cache=True, fastmath=True, inline="always")
def _fade(t):
    return t * t * t * (t * (t * 6.0 - 15.0) + 10.0)


@njit(cache=True, fastmath=True, inline="always")
def _hash3(ix, iy, iz, seed):
    h = (ix * 374761393 + iy * 668265263 + iz * 1440662683 + seed * 2654435761) & 0xFFFFFFFF
    h = ((h ^ (h >> 13)) * 1274126177) & 0xFFFFFFFF
    h = h ^ (h >> 16)
    return h * (1.0 / 4294967295.0)


@njit(cache=True, fastmath=True)
def value_noise3(x, y, z, seed):
    """Smooth value noise in [0, 1] on the unit lattice."""
    fx = math.floor(x)
    fy = math.floor(y)
    fz = math.floor(z)
    ix = np.int64(fx)
    iy = np.int64(fy)
    iz = np.int64(fz)
    u = _fade(x - fx)
    v = _fade(y - fy)
    w = _fade(z - fz)
    c000 = _hash3(ix, iy, iz, seed)
    c100 = _hash3(ix + 1, iy, iz, seed)
    c010 = _hash3(ix, iy + 1, iz, seed)
    c110 = _hash3(ix + 1, iy + 1, iz, seed)
    c001 = _hash3(ix, iy, iz + 1, seed)
    c101 = _hash3(ix + 1, iy, iz + 1, seed)
    c011 = _hash3(ix, iy + 1, iz + 1, seed)
    c111 = _hash3(ix + 1, iy + 1, iz + 1, seed)
    x00 = c000 + u * (c100 - c000)
    x10 = c010 + u * (c110 - c010)
    x01 = c001 + u * (c101 - c001)
    x11 = c011 + u * (c111 - c011)
    y0 = x00 + v * (x10 - x00)
    y1 = x01 + v * (x11 - x01)
    return y0 + w * (y1 - y0)


@njit(cache=True, fastmath=True)
def fbm3(x, y, z, period, octaves, seed):
    """Multi-octave value noise, zero mean, about [-1, 1]; finest detail ``period / 2^(o-1)``."""
    s = 1.0 / period
    amp = 1.0
    tot = 0.0
    norm = 0.0
    for o in range(octaves):
        tot += amp * (value_noise3(x * s, y * s, z * s, seed + 17 * o) - 0.5)
        norm += amp
        amp *= 0.6
        s *= 2.0
    return 2.0 * tot / norm


@njit(cache=True, fastmath=True)
def _hand_albedo(xr, yr, zr, skin, seed, out):
    """Skin colour at a rest-frame point: mottled, with fine pores and a few freckles."""
    v = fbm3(xr, yr, zr, 6.0, 4, seed)
    red = fbm3(xr + 31.7, yr - 12.1, zr + 5.3, 18.0, 2, seed + 101)
    fr = value_noise3(xr * 0.9, yr * 0.9, zr * 0.9, seed + 202)
    spot = 0.0
    if fr > 0.82:
        spot = min((fr - 0.82) * 4.0, 0.35)
    g = 1.0 + 0.32 * v - spot
    out[0] = skin[0] * g * (1.0 + 0.06 * red)
    out[1] = skin[1] * g * (1.0 - 0.05 * red)
    out[2] = skin[2] * g * (1.0 - 0.05 * red)


@njit(cache=True, fastmath=True, inline="always")
def _ray_capsule(ox, oy, oz, dx, dy, dz, bounds, j):
    """Interval ``(t0, t1)`` of a ray inside the capsule ``bounds[j]`` = a (3), b (3), radius.

    Conservative (the hull of the cylinder's and the end spheres' intervals);
    ``t1 < t0`` when the ray misses it.
    """
    R = bounds[j, 6]
    t0 = _BIG
    t1 = -_BIG
    # the two end spheres
    for e in range(2):
        cx = ox - bounds[j, 3 * e]
        cy = oy - bounds[j, 3 * e + 1]
        cz = oz - bounds[j, 3 * e + 2]
        b = cx * dx + cy * dy + cz * dz
        disc = b * b - (cx * cx + cy * cy + cz * cz - R * R)
        if disc > 0.0:
            sq = math.sqrt(disc)
            t0 = min(t0, -b - sq)
            t1 = max(t1, -b + sq)
    # the cylinder between them
    ux = bounds[j, 3] - bounds[j, 0]
    uy = bounds[j, 4] - bounds[j, 1]
    uz = bounds[j, 5] - bounds[j, 2]
    L = math.sqrt(ux * ux + uy * uy + uz * uz)
    if L > 1e-9:
        ux /= L
        uy /= L
        uz /= L
        cx = ox - bounds[j, 0]
        cy = oy - bounds[j, 1]
        cz = oz - bounds[j, 2]
        du = dx * ux + dy * uy + dz * uz
        cu = cx * ux + cy * uy + cz * uz
        px = dx - du * ux
        py = dy - du * uy
        pz = dz - du * uz
        qx = cx - cu * ux
        qy = cy - cu * uy
        qz = cz - cu * uz
        A = px * px + py * py + pz * pz
        B = qx * px + qy * py + qz * pz
        Cq = qx * qx + qy * qy + qz * qz - R * R
        if A > 1e-12:
            disc = B * B - A * Cq
            if disc > 0.0:
                sq = math.sqrt(disc)
                c0 = (-B - sq) / A
                c1 = (-B + sq) / A
                if abs(du) > 1e-12:
                    s0 = -cu / du
                    s1 = (L - cu) / du
                    if s0 > s1:
                        s0, s1 = s1, s0
                    c0 = max(c0, s0)
                    c1 = min(c1, s1)
                elif cu < 0.0 or cu > L:
                    c1 = c0 - 1.0
                if c1 >= c0:
                    t0 = min(t0, c0)
                    t1 = max(t1, c1)
    return t0, t1


@njit(cache=True, fastmath=True)
def _tile_candidates(ox, oy, oz, tx, ty, tz, thalf, bounds, cand):
    """Primitives whose bounding capsule may meet a tile's cone of rays; their count.

    Conservative: a capsule is dropped when its segment stays farther from
    the cone's axis than its radius plus the cone's radius at the capsule's
    far end.
    """
    n = 0
    tan_h = math.tan(min(thalf, 1.5))
    for j in range(bounds.shape[0]):
        ax = bounds[j, 0] - ox
        ay = bounds[j, 1] - oy
        az = bounds[j, 2] - oz
        ex = bounds[j, 3] - bounds[j, 0]
        ey = bounds[j, 4] - bounds[j, 1]
        ez = bounds[j, 5] - bounds[j, 2]
        R = bounds[j, 6]
        far = max(math.sqrt(ax * ax + ay * ay + az * az),
                  math.sqrt((ax + ex) ** 2 + (ay + ey) ** 2 + (az + ez) ** 2)) + R
        # closest points of the segment a + s e (s in [0, 1]) and of the axis
        # o + u (t far), u in [0, 1] (Ericson, Real-Time Collision Detection 5.1.9)
        fx = tx * far
        fy = ty * far
        fz = tz * far
        aa = ex * ex + ey * ey + ez * ez
        ff = fx * fx + fy * fy + fz * fz
        fr = fx * ax + fy * ay + fz * az
        sp = 0.0
        up = 0.0
        if aa <= 1e-12:
            up = min(max(fr / ff, 0.0), 1.0)
        else:
            c = ex * ax + ey * ay + ez * az
            b = ex * fx + ey * fy + ez * fz
            den = aa * ff - b * b
            if den > 1e-12 * aa * ff:
                sp = min(max((b * fr - c * ff) / den, 0.0), 1.0)
            up = (b * sp + fr) / ff
            if up < 0.0:
                up = 0.0
                sp = min(max(-c / aa, 0.0), 1.0)
            elif up > 1.0:
                up = 1.0
                sp = min(max((b - c) / aa, 0.0), 1.0)
        qx = ax + sp * ex - up * fx
        qy = ay + sp * ey - up * fy
        qz = az + sp * ez - up * fz
        delta = math.sqrt(qx * qx + qy * qy + qz * qz)
        if thalf >= 1.5 or delta <= R + far * tan_h:
            cand[n] = j
            n += 1
    return n


@njit(cache=True, fastmath=True)
def _gradient(px, py, pz, hand, ids, n, caps, cap_group, group_k, chain_k, xf, poly, poly_n,
              palm_r, palm_z0, sleeve):
    """Gradient direction of the hand's (or the sleeve's) distance at a point.

    The tetrahedral difference (four evaluations, step 0.02 mm).
    """
    h = 0.02
    gx = 0.0
    gy = 0.0
    gz = 0.0
    for v in range(4):
        sx = 1.0 if v == 0 or v == 3 else -1.0
        sy = 1.0 if v == 2 or v == 3 else -1.0
        sz = 1.0 if v == 1 or v == 3 else -1.0
        dh, ds, _ = scene_distance(px + h * sx, py + h * sy, pz + h * sz, ids, n, caps,
                                   cap_group, group_k, chain_k, xf, poly, poly_n, palm_r,
                                   palm_z0, sleeve)
        val = dh if hand else ds
        gx += sx * val
        gy += sy * val
        gz += sz * val
    return gx, gy, gz


@njit(cache=True, fastmath=True, inline="always")
def _background(r, bg_t, bg_rgb, bg_n, geo, rgb, steps):
    """Ray ``r`` misses the hand and the sleeve: it sees the background."""
    t = bg_t[r]
    geo[r, 0] = t
    geo[r, 5] = steps
    if math.isinf(t):
        geo[r, 1] = MAT_NONE
        for q in range(2, 5):
            geo[r, q] = 0.0
        for ch in range(3):
            rgb[r, ch] = 0.0
        return
    geo[r, 1] = MAT_WALL
    for q in range(3):
        geo[r, 2 + q] = bg_n[q]
    for ch in range(3):
        rgb[r, ch] = bg_rgb[r, ch]


@njit(cache=True, fastmath=True)
def _trace_tile(k, ox, oy, oz, dirs, order, tile_start, tile_dir, tile_half, caps, cap_group,
                group_k, chain_k, xf, cap_bone, poly, poly_n, palm_r, palm_z0, sleeve, bounds,
                skin, sleeve_rgb, light, ambient, seed, eps_rel, max_steps, bg_t, bg_rgb,
                bg_n, geo, rgb):
    """Trace the rays of tile ``k`` into the rows of ``geo`` and ``rgb`` (see
    :func:`trace_rays`).

    The tile's candidates are the primitives whose bounding capsule may meet
    its cone of rays; each ray then keeps those its line crosses, with the
    interval where it is inside each.
    """
    NP = bounds.shape[0]
    C = caps.shape[0]
    act = np.empty(NP, dtype=np.int64)
    span = np.empty((NP, 2))
    ids = np.empty(NP, dtype=np.int64)
    cand = np.empty(NP, dtype=np.int64)
    alb = np.empty(3)
    n_cand = _tile_candidates(ox, oy, oz, tile_dir[k, 0], tile_dir[k, 1], tile_dir[k, 2],
                              tile_half[k], bounds, cand)
    for i in range(tile_start[k], tile_start[k + 1]):
        r = order[i]
        if n_cand == 0:
            _background(r, bg_t, bg_rgb, bg_n, geo, rgb, 0)
            continue
        dx = dirs[r, 0]
        dy = dirs[r, 1]
        dz = dirs[r, 2]
        tmin = _BIG
        tmax = -_BIG
        n_in = 0
        for jj in range(n_cand):
            j = cand[jj]
            t0, t1 = _ray_capsule(ox, oy, oz, dx, dy, dz, bounds, j)
            if t1 > 0.0 and t1 >= t0:
                t0 = max(t0, 0.0)
                span[n_in, 0] = t0
                span[n_in, 1] = t1
                ids[n_in] = j
                n_in += 1
                tmin = min(tmin, t0)
                tmax = max(tmax, t1)
        mat = MAT_NONE
        t_hit = math.inf
        part = -1
        steps = 0
        if n_in > 0:
            # Over-relaxed sphere tracing (Keinert et al. 2014): steps of 1.5 d,
            # back to plain steps when two successive spheres leave a gap. Only
            # the primitives whose bounding capsule holds the point are
            # evaluated, and no step goes past the next capsule's entry.
            t = tmin
            omega = 1.5
            prev_r = 0.0
            step = 0.0
            for _ in range(max_steps):
                steps += 1
                nxt = _BIG
                na = 0
                for q in range(n_in):
                    if span[q, 0] <= t <= span[q, 1]:
                        act[na] = ids[q]
                        na += 1
                    elif span[q, 0] > t and span[q, 0] < nxt:
                        nxt = span[q, 0]
                px = ox + t * dx
                py = oy + t * dy
                pz = oz + t * dz
                dh, ds, pt = scene_distance(px, py, pz, act, na, caps, cap_group, group_k, chain_k,
                                            xf, poly, poly_n, palm_r, palm_z0, sleeve)
                d = min(dh, ds)
                rad = abs(d)
                fail = omega > 1.0 and rad + prev_r < step
                if fail:
                    step -= omega * step
                    omega = 1.0
                else:
                    if rad < eps_rel * t:
                        m_hit = MAT_HAND if dh <= ds else MAT_SLEEVE
                        # Probe a little further: a ray that is not closing in
                        # on the surface grazes past it (no hit, go on).
                        t_prev = t
                        d_prev = d
                        t = t + max(d, 0.25 * eps_rel * t)
                        dh, ds, pt2 = scene_distance(
                            ox + t * dx, oy + t * dy, oz + t * dz, act, na, caps, cap_group,
                            group_k, chain_k, xf, poly, poly_n, palm_r, palm_z0, sleeve)
                        d = dh if m_hit == MAT_HAND else ds
                        if d_prev > 0.0 and d >= d_prev:
                            omega = 1.0
                            prev_r = abs(d)
                            step = 0.0
                            if t > tmax:
                                break
                            continue
                        mat = m_hit
                        part = pt
                        # Refine onto the surface (for the clouds' depths):
                        # secant steps on d(t), each at most a pixel's footprint.
                        lim = 3.0 * eps_rel * t
                        for _r in range(3):
                            slope = (d_prev - d) / (t - t_prev)
                            if slope <= 1e-3 or abs(d) < 1e-5:
                                break
                            t_prev = t
                            d_prev = d
                            t += max(min(d / slope, lim), -lim)
                            dh, ds, pt2 = scene_distance(
                                ox + t * dx, oy + t * dy, oz + t * dz, act, na, caps,
                                cap_group, group_k, chain_k, xf, poly, poly_n, palm_r,
                                palm_z0, sleeve)
                            d = dh if mat == MAT_HAND else ds
                        t_hit = t
                        break
                    step = d * omega
                    if t + step > nxt:  # enter the next capsule, then look again
                        step = nxt - t + 1e-4
                prev_r = rad
                t += step
                if t > tmax:
                    break
            na = 0
            for q in range(n_in):  # the primitives at the hit, for its normal
                if span[q, 0] <= t_hit + 0.1 and t_hit - 0.1 <= span[q, 1]:
                    act[na] = ids[q]
                    na += 1
        if mat == MAT_NONE:
            _background(r, bg_t, bg_rgb, bg_n, geo, rgb, steps)
            continue
        geo[r, 0] = t_hit
        geo[r, 1] = mat
        geo[r, 5] = steps
        px = ox + t_hit * dx
        py = oy + t_hit * dy
        pz = oz + t_hit * dz
        gx, gy, gz = _gradient(px, py, pz, mat == MAT_HAND, act, na, caps, cap_group,
                               group_k, chain_k, xf, poly, poly_n, palm_r, palm_z0, sleeve)
        gn = math.sqrt(gx * gx + gy * gy + gz * gz)
        if gn > 0.0:
            nx = gx / gn
            ny = gy / gn
            nz = gz / gn
        else:
            nx = -dx
            ny = -dy
            nz = -dz
        bone = 0
        if mat == MAT_HAND and part >= 0 and part < C:
            bone = cap_bone[part]
        xr = xf[bone, 0] * px + xf[bone, 1] * py + xf[bone, 2] * pz + xf[bone, 9]
        yr = xf[bone, 3] * px + xf[bone, 4] * py + xf[bone, 5] * pz + xf[bone, 10]
        zr = xf[bone, 6] * px + xf[bone, 7] * py + xf[bone, 8] * pz + xf[bone, 11]
        if mat == MAT_HAND:
            _hand_albedo(xr, yr, zr, skin, seed, alb)
        else:
            v = fbm3(xr, yr, zr, 5.0, 3, seed + 303)
            weave = math.sin(xr * 2.4) * math.sin(yr * 2.4 + zr * 2.4)
            gs = 1.0 + 0.25 * v + 0.04 * weave
            for ch in range(3):
                alb[ch] = sleeve_rgb[ch] * gs
        lam = nx * light[0] + ny * light[1] + nz * light[2]
        if lam < 0.0:
            lam = 0.0
        shade = ambient + (1.0 - ambient) * lam
        geo[r, 2] = nx
        geo[r, 3] = ny
        geo[r, 4] = nz
        for ch in range(3):
            rgb[r, ch] = alb[ch] * shade


@njit(cache=True, fastmath=True, parallel=True)
def trace_rays(origin, dirs, order, tile_start, tile_dir, tile_half, caps, cap_group,
               group_k, chain_k, xf, cap_bone, poly, poly_n, palm_r, palm_z0, sleeve, bounds,
               skin, sleeve_rgb, light, ambient, seed, eps_rel, max_steps, bg_t, bg_rgb, bg_n):
    """Trace rays from one origin through the scene, tile by tile.

    Parameters
    ----------
    origin : ndarray, shape (3,)
        The rays' common origin (mm), world frame.
    dirs : ndarray, shape (N, 3)
        Unit directions, world frame.
    order : ndarray of int, shape (N,)
        The rays grouped by tile: tile ``k`` holds rays
        ``order[tile_start[k]:tile_start[k + 1]]``.
    tile_start : ndarray of int, shape (T + 1,)
    tile_dir : ndarray, shape (T, 3)
        Unit axis of each tile's cone of rays.
    tile_half : ndarray, shape (T,)
        Half angle (radians) of the cone, containing all its rays.
    (scene arrays)
        See the module docstring; ``skin`` and ``sleeve_rgb`` (3,) base
        albedos; ``light`` (3,) unit vector toward the light; ``ambient`` in
        [0, 1].
    eps_rel : float
        A ray hits when the distance falls below ``eps_rel * t`` (a fraction
        of the pixel footprint).
    max_steps : int
        Sphere-tracing steps at most.
    bg_t : ndarray, shape (N,)
        What each ray sees behind the hand: its distance (mm, inf for
        nothing)...
    bg_rgb : ndarray, shape (N, 3), float32
        ... its colour ...
    bg_n : ndarray, shape (3,)
        ... and its normal (the background is the wall, :data:`MAT_WALL`).

    Returns
    -------
    geo : ndarray, shape (N, 6), float32
        Per ray (input order): ``t`` (mm along the ray), material, the
        outward unit normal (3) and the number of sphere-tracing steps.
    rgb : ndarray, shape (N, 3), float32
        The shaded colour (linear, about 0-1).
    """
    N = dirs.shape[0]
    geo = np.empty((N, 6), dtype=np.float32)
    rgb = np.empty((N, 3), dtype=np.float32)
    T = tile_start.shape[0] - 1
    ox = origin[0]
    oy = origin[1]
    oz = origin[2]
    for k in prange(T):
        _trace_tile(k, ox, oy, oz, dirs, order, tile_start, tile_dir, tile_half, caps,
                    cap_group, group_k, chain_k, xf, cap_bone, poly, poly_n, palm_r, palm_z0,
                    sleeve, bounds, skin, sleeve_rgb, light, ambient, seed, eps_rel, max_steps,
                    bg_t, bg_rgb, bg_n, geo, rgb)
    return geo, rgb


@njit(cache=True, fastmath=True)
def scene_distances(points, caps, cap_group, group_k, chain_k, xf, poly, poly_n, palm_r,
                    palm_z0, sleeve):
    """Signed distances of points to the hand and to the sleeve, shape (N, 2)."""
    N = points.shape[0]
    ids = np.arange(caps.shape[0] + 2)
    out = np.empty((N, 2))
    for i in range(N):
        dh, ds, _ = scene_distance(points[i, 0], points[i, 1], points[i, 2], ids, ids.shape[0],
                                   caps, cap_group, group_k, chain_k, xf, poly, poly_n, palm_r,
                                   palm_z0, sleeve)
        out[i, 0] = dh
        out[i, 1] = ds
    return out
