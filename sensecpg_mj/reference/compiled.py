"""The point-mass model's sub-steps, compiled with Numba: the same equations as
`pointmass.PointMassModel._forces` and `._integrate`, one call per control step for the
whole population.

The NumPy methods stay the readable definition. This module repeats them element by
element, in the same order of floating-point operations, so that the two agree to the
last bit on the same inputs (`tests/test_compiled.py` steps both from the same states and
compares them); a change to one is a change to both. `PointMassModel(..., compiled=True)`
selects it. Numba is an optional dependency (the `fast` extra).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["available", "integrate", "integrate_implicit", "MISSING"]

MISSING = (
    "the compiled point-mass engine needs Numba: pip install -e '.[fast]' (or pip install numba), "
    "or use the NumPy model (compiled=False)"
)

try:
    import numba
except ImportError:  # pragma: no cover - exercised where numba is absent
    numba = None


def available() -> bool:
    """Whether Numba is installed, so that `integrate` can run."""
    return numba is not None


# Indices into the float parameter vector `par` and the flag vector `flags`.
(
    K_SEG,
    C_SEG,
    R_SEG,
    K_TS,
    C_TS,
    K_RTTS,
    GRAVITY,
    K_GRIP,
    C_GRIP,
    ETA_DYNAMIC,
    ETA_STATIC,
    ETA_VISCOSITY,
    MASS,
    STEP_X,
    STEP_HEIGHT,
    FACE_BLOCK_Z,
    FACE_GAP,
    STATIC_SPEED,
    DT,
) = range(19)
N_PAR = 19
AXIAL, CEILING, FROZEN, CONTACT, ON_STEP, VISCOUS = range(6)
N_FLAGS = 6


def _py_floor(x, par, on_step):
    """r_seg + h(x): the lowest z of a centre (`PointMassModel._floor`)."""
    if on_step:
        return par[R_SEG] + (par[STEP_HEIGHT] if x >= par[STEP_X] else 0.0)
    return par[R_SEG]


def _py_max0(v):
    """np.maximum(v, 0.0), NaN included."""
    if v != v:
        return v
    return v if v > 0.0 else 0.0


def _py_forces(x, z, vx, vz, on, grip, xg, zg, targets, ext, par, flags, fx, fz, held, pressed, work):
    """`PointMassModel._forces` for one copy: fills fx, fz (total forces), held and pressed."""
    n = x.shape[0]
    ux, uz, lx, lz, dal = work[0], work[1], work[2], work[3], work[4]
    for j in range(n):
        fx[j] = ext[j, 0]
        fz[j] = ext[j, 1]
    # Links: Kelvin-Voigt elements, rest length 2 r_seg.
    two_r = 2.0 * par[R_SEG]
    for i in range(n - 1):
        dx, dz = x[i + 1] - x[i], z[i + 1] - z[i]
        dvx, dvz = vx[i + 1] - vx[i], vz[i + 1] - vz[i]
        length = math.sqrt(dx * dx + dz * dz)  # not hypot: as the NumPy model (pointmass._hypot)
        ux[i], uz[i] = dx / length, dz / length
        spring = par[K_SEG] * (length - two_r)
        if flags[AXIAL]:
            axial = spring + par[C_SEG] * (dvx * ux[i] + dvz * uz[i])
            lx[i], lz[i] = axial * ux[i], axial * uz[i]
        else:
            lx[i], lz[i] = spring * ux[i] + par[C_SEG] * dvx, spring * uz[i] + par[C_SEG] * dvz
        dal[i] = (dx * dvz - dz * dvx) / (dx * dx + dz * dz)  # d(alpha)/dt of the link
    for i in range(n - 1):
        fx[i] += lx[i]
        fz[i] += lz[i]
    for i in range(n - 1):
        fx[i + 1] -= lx[i]
        fz[i + 1] -= lz[i]
    # Bending: TS (target 0) and RTTS torques at the interior segments, as forces T / (2 r_seg).
    m = n - 2
    f = work[5]
    for j in range(m):
        ax_, az_, bx_, bz_ = x[j + 1] - x[j], z[j + 1] - z[j], x[j + 2] - x[j + 1], z[j + 2] - z[j + 1]
        theta = math.atan2(az_ * bx_ - ax_ * bz_, ax_ * bx_ + az_ * bz_)
        dtheta = dal[j] - dal[j + 1]
        torque = -par[K_TS] * theta - par[C_TS] * dtheta + par[K_RTTS] * (targets[j] - theta)
        f[j] = torque / two_r
    for j in range(m):
        fx[j] += f[j] * uz[j]
    for j in range(m):
        fz[j] -= f[j] * ux[j]
    for j in range(m):
        fx[j + 2] += f[j] * uz[j + 1]
    for j in range(m):
        fz[j + 2] -= f[j] * ux[j + 1]
    for j in range(m):
        fx[j + 1] -= f[j] * (uz[j] + uz[j + 1])
    for j in range(m):
        fz[j + 1] += f[j] * (ux[j] + ux[j + 1])
    # Gravity, towards the substrate (away from it on the ceiling).
    g = par[GRAVITY]
    for j in range(n):
        fz[j] += g if flags[CEILING] else -g
    for j in range(n):
        # Grippers: x spring-damper to the grip point; the z force is cancelled.
        fgx = (-par[K_GRIP] * (x[j] - xg[j]) - par[C_GRIP] * vx[j]) if grip[j] else 0.0
        if flags[FROZEN]:
            fgz = -fz[j] if grip[j] else 0.0
            support = on[j]
        else:
            fgz = (-par[K_GRIP] * (z[j] - zg[j]) - par[C_GRIP] * vz[j]) if grip[j] else 0.0
            support = on[j] or (grip[j] and z[j] <= _floor(x[j], par, flags[ON_STEP]) and flags[CONTACT])
        # Contact: the normal force cancels the force towards the substrate.
        normal = _max0(-(fz[j] + (fgz if (support and grip[j]) else 0.0))) if support else 0.0
        # Friction on touching, free masses.
        v = vx[j]
        moving = abs(v) > par[STATIC_SPEED]
        sign = 1.0 if v > 0.0 else (-1.0 if v < 0.0 else (0.0 if v == 0.0 else v))
        dynamic = -sign * par[ETA_DYNAMIC] * normal
        if flags[VISCOUS]:
            dynamic = dynamic - par[ETA_VISCOSITY] * v
        lim = par[ETA_STATIC] * normal
        static = min(max(-fx[j], -lim), lim)
        friction = (dynamic if moving else static) if on[j] else 0.0
        held[j] = on[j] and not moving and abs(fx[j]) <= lim
        pressed[j] = normal > 0.0
        fx[j] = fx[j] + friction + fgx
        fz[j] = fz[j] + normal + fgz


def _py_integrate(x, z, vx, vz, ax, az, xg, zg, grip, targets, ext, par, flags, n_sub):
    """`PointMassModel._integrate` for the whole population (P, N), in place: `n_sub`
    velocity-Verlet sub-steps with the constraints after each."""
    p, n = x.shape
    dt = par[DT]
    half_dt2 = 0.5 * dt * dt
    mass = par[MASS]
    frozen, contact = flags[FROZEN], flags[CONTACT]
    step = flags[ON_STEP] and contact
    for c in range(p):
        work = np.empty((6, n))
        xn, zn = np.empty(n), np.empty(n)
        fx, fz = np.empty(n), np.empty(n)
        held = np.zeros(n, dtype=np.bool_)
        pressed = np.zeros(n, dtype=np.bool_)
        on = np.zeros(n, dtype=np.bool_)
        blocked = np.zeros(n, dtype=np.bool_)
        floor = np.empty(n)
        xc, zc, vxc, vzc, axc, azc = x[c], z[c], vx[c], vz[c], ax[c], az[c]
        gc, xgc, zgc, tc, ec = grip[c], xg[c], zg[c], targets[c], ext[c]
        for _ in range(n_sub):
            for j in range(n):
                xn[j] = xc[j] + vxc[j] * dt + axc[j] * half_dt2
                zn[j] = zc[j] + vzc[j] * dt + azc[j] * half_dt2
                if frozen and gc[j]:
                    zn[j] = zc[j]  # a held z is frozen
                if step:
                    blocked[j] = xc[j] < par[STEP_X] and xn[j] >= par[STEP_X] and zn[j] < par[FACE_BLOCK_Z]
                    if blocked[j]:
                        xn[j] = par[STEP_X] - par[FACE_GAP]
                        vxc[j] = min(vxc[j], 0.0)
                if contact:
                    floor[j] = _floor(xn[j], par, flags[ON_STEP])
                    if zn[j] < floor[j] and not (gc[j] and frozen):
                        zn[j] = floor[j]
                        vzc[j] = _max0(vzc[j])
                    on[j] = zn[j] <= floor[j] and not gc[j]
                else:
                    on[j] = False
            _forces(xn, zn, vxc, vzc, on, gc, xgc, zgc, tc, ec, par, flags, fx, fz, held, pressed, work)
            for j in range(n):
                ax1, az1 = fx[j] / mass, fz[j] / mass
                vxc[j] = vxc[j] + (axc[j] + ax1) * (0.5 * dt)
                vzc[j] = vzc[j] + (azc[j] + az1) * (0.5 * dt)
                # Velocity constraints: held z, substrate, face, static friction.
                if frozen:
                    vzc[j] = 0.0 if gc[j] else (_max0(vzc[j]) if on[j] else vzc[j])
                elif contact and (on[j] or (gc[j] and zn[j] <= floor[j])):
                    vzc[j] = _max0(vzc[j])
                if step and blocked[j]:
                    vxc[j] = min(vxc[j], 0.0)
                if held[j]:
                    vxc[j] = 0.0
                xc[j], zc[j], axc[j], azc[j] = xn[j], zn[j], ax1, az1


BAND = 5
"""Half-bandwidth of the implicit sub-step's matrix, dofs interleaved (x_0, z_0, x_1, ...):
a TS damper couples three neighbouring masses, six dofs."""


def _py_add_block(band, i, j, s, bxx, bxz, bzx, bzz):
    """band[(i, j) block] += s * [[bxx, bxz], [bzx, bzz]] (masses i, j; band storage)."""
    r, c = 2 * i, 2 * j
    band[r, c - r + BAND] += s * bxx
    band[r, c + 1 - r + BAND] += s * bxz
    band[r + 1, c - r - 1 + BAND] += s * bzx
    band[r + 1, c + 1 - r - 1 + BAND] += s * bzz


def _py_assemble(x, z, vx, on, grip, par, flags, band):
    """m I - dt dF/dv for one copy in band storage (`PointMassModel._damping_jacobian`)."""
    n = x.shape[0]
    dt, c_seg = par[DT], par[C_SEG]
    band[:, :] = 0.0
    for r in range(2 * n):
        band[r, BAND] = par[MASS]
    for i in range(n - 1):
        dx, dz = x[i + 1] - x[i], z[i + 1] - z[i]
        length = math.sqrt(dx * dx + dz * dz)  # not hypot: as the NumPy model (pointmass._hypot)
        ux, uz = dx / length, dz / length
        if flags[AXIAL]:
            bxx, bxz, bzz = c_seg * ux * ux, c_seg * ux * uz, c_seg * uz * uz
        else:
            bxx, bxz, bzz = c_seg, 0.0, c_seg
        _add_block(band, i, i, dt, bxx, bxz, bxz, bzz)
        _add_block(band, i + 1, i + 1, dt, bxx, bxz, bxz, bzz)
        _add_block(band, i, i + 1, -dt, bxx, bxz, bxz, bzz)
        _add_block(band, i + 1, i, -dt, bxx, bxz, bxz, bzz)
    scale = dt * par[C_TS] / (2.0 * par[R_SEG])  # -dt times the Jacobian's -c_TS / (2 r_seg)
    gx, gz, hx, hz = np.empty(3), np.empty(3), np.empty(3), np.empty(3)
    for j in range(n - 2):
        ax_, az_, bx_, bz_ = x[j + 1] - x[j], z[j + 1] - z[j], x[j + 2] - x[j + 1], z[j + 2] - z[j + 1]
        la, lb = math.sqrt(ax_ * ax_ + az_ * az_), math.sqrt(bx_ * bx_ + bz_ * bz_)
        nax, naz, nbx, nbz = -az_ / la, ax_ / la, -bz_ / lb, bx_ / lb
        gx[0], gz[0], gx[1], gz[1], gx[2], gz[2] = -nax, -naz, nax + nbx, naz + nbz, -nbx, -nbz
        wax, waz, wbx, wbz = nax / la, naz / la, nbx / lb, nbz / lb
        hx[0], hz[0], hx[1], hz[1], hx[2], hz[2] = -wax, -waz, wax + wbx, waz + wbz, -wbx, -wbz
        for a in range(3):
            for c in range(3):
                _add_block(band, j + a, j + c, scale, gx[a] * hx[c], gx[a] * hz[c], gz[a] * hx[c], gz[a] * hz[c])
    for j in range(n):
        if grip[j]:
            band[2 * j, BAND] += dt * par[C_GRIP]
            if not flags[FROZEN]:
                band[2 * j + 1, BAND] += dt * par[C_GRIP]
        if flags[VISCOUS] and on[j] and abs(vx[j]) > par[STATIC_SPEED]:
            band[2 * j, BAND] += dt * par[ETA_VISCOSITY]


def _py_fix(band, rhs, r, value):
    """Replace row r by dv_r = value."""
    for k in range(2 * BAND + 1):
        band[r, k] = 0.0
    band[r, BAND] = 1.0
    rhs[r] = value


def _py_solve_band(band, rhs):
    """Solve band x = rhs in place (rhs becomes x): LU without pivoting, which the matrix
    allows (m on the diagonal plus dt times dampers that dissipate, or a fixed row)."""
    nd = rhs.shape[0]
    for k in range(nd):
        piv = band[k, BAND]
        for i in range(k + 1, min(k + BAND + 1, nd)):
            lik = band[i, k - i + BAND] / piv
            if lik != 0.0:
                for j in range(k + 1, min(k + BAND + 1, nd)):
                    band[i, j - i + BAND] -= lik * band[k, j - k + BAND]
                rhs[i] -= lik * rhs[k]
    for k in range(nd - 1, -1, -1):
        s = rhs[k]
        for j in range(k + 1, min(k + BAND + 1, nd)):
            s -= band[k, j - k + BAND] * rhs[j]
        rhs[k] = s / band[k, BAND]


def _py_integrate_implicit(x, z, vx, vz, xg, zg, grip, targets, ext, par, flags, n_sub):
    """`PointMassModel._integrate_implicit` for the whole population (P, N), in place."""
    p, n = x.shape
    dt = par[DT]
    frozen, contact = flags[FROZEN], flags[CONTACT]
    step = flags[ON_STEP] and contact
    for c in range(p):
        work = np.empty((6, n))
        fx, fz = np.empty(n), np.empty(n)
        held = np.zeros(n, dtype=np.bool_)
        pressed = np.zeros(n, dtype=np.bool_)
        on = np.zeros(n, dtype=np.bool_)
        band = np.empty((2 * n, 2 * BAND + 1))
        dv = np.empty(2 * n)
        xc, zc, vxc, vzc = x[c], z[c], vx[c], vz[c]
        gc, xgc, zgc, tc, ec = grip[c], xg[c], zg[c], targets[c], ext[c]
        for _ in range(n_sub):
            for j in range(n):
                on[j] = contact and zc[j] <= _floor(xc[j], par, flags[ON_STEP]) and not gc[j]
            _forces(xc, zc, vxc, vzc, on, gc, xgc, zgc, tc, ec, par, flags, fx, fz, held, pressed, work)
            _assemble(xc, zc, vxc, on, gc, par, flags, band)
            for j in range(n):
                dv[2 * j], dv[2 * j + 1] = dt * fx[j], dt * fz[j]
            for j in range(n):
                if held[j]:
                    _fix(band, dv, 2 * j, -vxc[j])
                elif step and xc[j] == par[STEP_X] - par[FACE_GAP] and zc[j] < par[FACE_BLOCK_Z] and fx[j] > 0.0:
                    _fix(band, dv, 2 * j, 0.0)  # stopped at the step's face
                if frozen and gc[j]:
                    _fix(band, dv, 2 * j + 1, -vzc[j])
                elif pressed[j]:
                    _fix(band, dv, 2 * j + 1, 0.0)
            _solve_band(band, dv)
            for j in range(n):
                vxc[j] += dv[2 * j]
                vzc[j] += dv[2 * j + 1]
                if contact and (on[j] or (gc[j] and not frozen and zc[j] <= _floor(xc[j], par, flags[ON_STEP]))):
                    vzc[j] = _max0(vzc[j])
                xn, zn = xc[j] + dt * vxc[j], zc[j] + dt * vzc[j]
                if frozen and gc[j]:
                    zn = zc[j]
                if step and xc[j] < par[STEP_X] and xn >= par[STEP_X] and zn < par[FACE_BLOCK_Z]:
                    xn = par[STEP_X] - par[FACE_GAP]
                    vxc[j] = min(vxc[j], 0.0)
                if contact:
                    fl = _floor(xn, par, flags[ON_STEP])
                    if zn < fl and not (gc[j] and frozen):
                        zn = fl
                        vzc[j] = _max0(vzc[j])
                xc[j], zc[j] = xn, zn


if numba is not None:
    _floor = numba.njit(cache=True)(_py_floor)
    _max0 = numba.njit(cache=True)(_py_max0)
    _forces = numba.njit(cache=True)(_py_forces)
    _integrate_jit = numba.njit(cache=True)(_py_integrate)
    _add_block = numba.njit(cache=True)(_py_add_block)
    _assemble = numba.njit(cache=True)(_py_assemble)
    _fix = numba.njit(cache=True)(_py_fix)
    _solve_band = numba.njit(cache=True)(_py_solve_band)
    _implicit_jit = numba.njit(cache=True)(_py_integrate_implicit)
else:  # pragma: no cover
    _floor, _max0, _forces, _integrate_jit = _py_floor, _py_max0, _py_forces, None
    _add_block, _assemble, _fix, _solve_band, _implicit_jit = _py_add_block, _py_assemble, _py_fix, _py_solve_band, None


def integrate(x, z, vx, vz, ax, az, xg, zg, grip, targets, ext, par, flags, n_sub: int) -> None:
    """One control step of sub-steps for every copy, in place (see `_py_integrate`)."""
    if _integrate_jit is None:
        raise RuntimeError(MISSING)
    _integrate_jit(x, z, vx, vz, ax, az, xg, zg, grip, targets, ext, par, flags, n_sub)


def integrate_implicit(x, z, vx, vz, xg, zg, grip, targets, ext, par, flags, n_sub: int) -> None:
    """One control step of implicit sub-steps for every copy, in place (see
    `_py_integrate_implicit`)."""
    if _implicit_jit is None:
        raise RuntimeError(MISSING)
    _implicit_jit(x, z, vx, vz, xg, zg, grip, targets, ext, par, flags, n_sub)
