"""The DEM system: particle state, box (``dem/box.py``), contact law and the step driver around the kernels."""
from __future__ import annotations

import math
from dataclasses import asdict

import numpy as np

from granflow.dem import engine as E
from granflow.dem.box import Box
from granflow.dem.contact import HookeHistory

__all__ = ["Box", "DEMSystem", "INERTIA_FACTORS"]

#: moment of inertia I = factor m r^2. "sphere" (2/5) is the default: the particles are spheres
#: whose centres move in a plane (the mass is the sphere mass, docs/physics.md#dem-contact-law, as MFIX's 2D
#: DEM has it, and LAMMPS ``fix nve/sphere`` uses 2/5); "disk" (1/2) is a flat disk.
INERTIA_FACTORS = {"sphere": 0.4, "disk": 0.5}


def _check_threads(threads):
    import os

    import numba

    threads = int(threads)
    top = numba.config.NUMBA_NUM_THREADS
    if not 1 <= threads <= top:
        raise ValueError(f"threads = {threads!r} outside the allowed range [1, {top}]")
    if threads > 1:
        # The threaded kernel opens a few parallel regions per time step (~25 us of work for
        # the 1528-disk cell). With OpenMP's default passive wait, waking the threads cost
        # ~800 us per region on a busy 2-core machine, against ~2 us when they spin. Only takes
        # effect if set before the OpenMP runtime starts (the first parallel call).
        os.environ.setdefault("OMP_WAIT_POLICY", "ACTIVE")
    return threads


class DEMSystem:
    """2D soft-sphere system: state (structure of arrays) plus box, law and time step.

    Parameters
    ----------
    x, y, vx, vy, omega, radius, mass : array_like (N,)
        Initial positions [m], velocities [m/s], spins [rad/s], radii [m], masses [kg].
    box : Box
    law : HookeHistory
    dt : float
        Time step [s].
    skin : float
        Neighbour-list skin [m]; pairs within r_i + r_j + skin are listed.
    inertia : {"sphere", "disk"}
        Moment of inertia convention (``INERTIA_FACTORS``).
    threads : int
        1: the serial kernel. More: the threaded kernel on that many numba threads (its
        results do not depend on the thread count, and differ from the serial kernel's only by
        the order of floating-point additions).

    Notes
    -----
    Integrator: velocity Verlet with forces from the half-step velocities (LAMMPS
    ``fix nve/sphere`` + ``run``): v += dt/2 F/m, x += dt v, F(x, v), v += dt/2 F/m; likewise
    omega with the torque. Second order for velocity-independent forces.
    """

    def __init__(self, x, y, vx, vy, omega, radius, mass, box: Box, law: HookeHistory, dt,
                 skin, inertia="sphere", threads=1):
        N = len(x)
        if N < 1:
            raise ValueError("a DEM system needs at least one particle")
        if inertia not in INERTIA_FACTORS:
            raise ValueError(f"inertia = {inertia!r} not one of {sorted(INERTIA_FACTORS)}")
        if not (dt > 0.0 and math.isfinite(dt)):
            raise ValueError(f"dt = {dt!r} outside the allowed range (0, inf)")
        radius = np.asarray(radius, dtype=np.float64) * np.ones(N)
        mass = np.asarray(mass, dtype=np.float64) * np.ones(N)
        if np.any(radius <= 0.0) or np.any(mass <= 0.0):
            raise ValueError("radius and mass must be > 0 for every particle")
        if not (skin > 0.0):
            raise ValueError(f"skin = {skin!r} outside the allowed range (0, inf)")
        rc = 2.0 * radius.max() + skin
        # minimum image with the 3x3 stencil needs the box at least two cutoffs across
        if box.L < 2.0 * rc:
            raise ValueError(f"box L = {box.L!r} below twice the neighbour cutoff {2 * rc!r}")
        if box.periodic_y and box.Ly < 2.0 * rc:
            raise ValueError(f"box Ly = {box.Ly!r} below twice the neighbour cutoff {2 * rc!r}")
        if box.bin and box.orifice_hi > box.orifice_lo and box.orifice_hi - box.orifice_lo <= 2.0 * radius.max():
            # a disk over the orifice would touch both edges at once (one plate history)
            raise ValueError(f"orifice width {box.orifice_hi - box.orifice_lo!r} not above the largest "
                             f"diameter {2.0 * radius.max()!r}")
        self.box = box
        self.law = law
        self.dt = float(dt)
        self.skin = float(skin)
        self.inertia = inertia
        self.threads = threads
        P = np.zeros((E.NF, N), dtype=np.float64)
        P[E.IX] = x
        P[E.IY] = y
        P[E.IVX] = vx
        P[E.IVY] = vy
        P[E.IOM] = omega
        P[E.IR] = radius
        P[E.IM] = mass
        P[E.II] = INERTIA_FACTORS[inertia] * mass * radius**2
        self.P = P
        self.pid = np.arange(N, dtype=np.int64)
        self.nb_start = np.zeros(N + 1, dtype=np.int64)
        self.nb_j = np.zeros(0, dtype=np.int64)
        self.H = np.zeros((2, 0), dtype=np.float64)
        self.step_count = 0
        self.time = 0.0
        self.acc = np.zeros(E.NACC)
        self._geom = self._make_geom()
        self._law = law.as_array()
        self._rebuild()
        # setup force evaluation, without advancing the history (as LAMMPS's setup)
        E.compute_forces(self.P, self.nb_start, self.nb_j, self.H, self._geom, self._law, False,
                         np.zeros(E.NACC))

    @property
    def threads(self):
        """numba threads of the step kernel (1: serial kernel)."""
        return self._threads

    @threads.setter
    def threads(self, value):
        self._threads = _check_threads(value)

    # ----------------------------------------------------------------- internals
    def _make_geom(self):
        b = self.box
        rc = 2.0 * float(self.P[E.IR].max()) + self.skin
        g = np.zeros(len(E.GEOM_FIELDS))
        g[E.G_L] = b.L
        g[E.G_LY] = b.Ly
        g[E.G_PERY] = 1.0 if b.periodic_y else 0.0
        g[E.G_WALLS] = E.WALLS_BIN if b.bin else (E.WALLS_FLAT if b.walls else E.WALLS_NONE)
        g[E.G_NOPERX] = 0.0 if b.periodic_x else 1.0
        g[E.G_BIN_YP] = b.plate_y
        g[E.G_BIN_XLO] = b.orifice_lo
        g[E.G_BIN_XHI] = b.orifice_hi
        g[E.G_SKIN] = self.skin
        g[E.G_CELL] = rc
        g[E.G_ULO] = b.U_lo
        g[E.G_UHI] = b.U_hi
        g[E.G_GX] = b.g_x
        g[E.G_GY] = b.g_y
        g[E.G_DT] = self.dt
        g[E.G_LE] = 1.0 if b.lees_edwards else 0.0
        g[E.G_LE_U] = b.U_le
        return g

    def _rebuild(self):
        self.P, self.pid, self.nb_start, self.nb_j, self.H = E.rebuild(
            self.P, self.pid, self.nb_start, self.nb_j, self.H, self._geom)

    def set_box(self, box: Box):
        """Change the boundaries (e.g. open the bin's orifice); the particles stay as they are."""
        if (box.L, box.Ly, box.periodic_x, box.periodic_y) != (self.box.L, self.box.Ly, self.box.periodic_x,
                                                               self.box.periodic_y):
            raise ValueError("set_box keeps the box's size and periodicity")
        off = self._geom[[E.G_LE_OFF, E.G_LE_OFF0]].copy()
        self.box = box
        self._geom = self._make_geom()
        self._geom[[E.G_LE_OFF, E.G_LE_OFF0]] = off  # a Lees-Edwards cell keeps its images where they are

    def remove(self, keep):
        """Remove the particles whose entry of ``keep`` (by current index, ``P``'s column) is False;
        the others keep their contacts and histories. Their ids stay as they were."""
        keep = np.asarray(keep, dtype=np.bool_)
        if keep.all():
            return
        if not keep.any():
            raise ValueError("remove: a DEM system needs at least one particle")
        self.P, self.pid, self.nb_start, self.nb_j, self.H = E.compact(
            self.P, self.pid, self.nb_start, self.nb_j, self.H, keep)

    def relocate(self, idx, x, y, vx, vy):
        """Put the particles at current indices ``idx`` at (x, y) with velocity (vx, vy), no spin
        and no contact history (they left their contacts), then rebuild the list."""
        idx = np.asarray(idx, dtype=np.int64)
        if idx.size == 0:
            return
        moved = np.zeros(self.n, dtype=np.bool_)
        moved[idx] = True
        E.forget_pairs(self.nb_start, self.nb_j, self.H, moved)
        P = self.P
        P[E.IX, idx], P[E.IY, idx], P[E.IVX, idx], P[E.IVY, idx] = x, y, vx, vy
        P[E.IOM, idx] = 0.0
        # free of contacts where they are put: the force of the next opening kick is gravity
        P[E.IFX, idx] = P[E.IM, idx] * self.box.g_x
        P[E.IFY, idx] = P[E.IM, idx] * self.box.g_y
        P[E.ITQ, idx] = 0.0
        for row in (E.IWLO, E.IWHI, E.IBSL, E.IBSR, E.IBP1, E.IBP2):
            P[row, idx] = 0.0
        self._rebuild()
        self.acc[E.A_REBUILDS] += 1.0

    # ----------------------------------------------------------------- stepping
    @property
    def n(self):
        """Number of particles."""
        return self.P.shape[1]

    def run(self, nsteps, prof=None):
        """Advance ``nsteps`` steps in one compiled call; raises FloatingPointError on NaN.
        ``prof``: an int64 array of ``clock.PROF_FIELDS`` slots that gets the kernel's cycles per
        loop (``profile`` reads it)."""
        nsteps = int(nsteps)
        if nsteps <= 0:
            return
        before = int(self.acc[E.A_STEPS])
        state = (self.P, self.pid, self.nb_start, self.nb_j, self.H, self._geom, self._law, nsteps, self.acc)
        if self.threads > 1:
            import numba

            numba.set_num_threads(self.threads)
            out = E.run_steps_threaded(*state, prof)
        else:
            out = E.run_steps(*state, prof)
        self.P, self.pid, self.nb_start, self.nb_j, self.H, ok = out
        done = int(self.acc[E.A_STEPS]) - before
        self.step_count += done
        # time from the step count, not by summing dt, so a resumed run has the same clock
        self.time = self.step_count * self.dt
        if not ok:
            raise FloatingPointError(
                f"non-finite position or velocity at step {self.step_count + 1} "
                f"(t = {self.time:.6g} s): the time step is too large or the state is corrupt")

    def profile(self, nsteps):
        """Advance ``nsteps`` steps and say where the time went: a dict of microseconds per step
        in each of the kernel's loops (``clock.PROF_FIELDS``: rebuild, pairs, walls, integration,
        other), their total, the wall time per step, the rebuilds per step and the cost of one
        rebuild (us), measured with the processor's cycle counter inside the kernel."""
        from granflow.dem.clock import PROF_FIELDS, tsc_rate

        prof = np.zeros(len(PROF_FIELDS), np.int64)
        self.run(1, prof)  # compile or load the cache
        prof[:] = 0
        r0 = self.acc[E.A_REBUILDS]
        rate = tsc_rate()
        import time

        t0 = time.perf_counter()
        self.run(nsteps, prof)
        wall = time.perf_counter() - t0
        out = {k: float(v) / rate / nsteps * 1e6 for k, v in zip(PROF_FIELDS, prof)}
        out["total"] = sum(out[k] for k in PROF_FIELDS)
        out["wall"] = wall / nsteps * 1e6
        out["rebuilds_per_step"] = float(self.acc[E.A_REBUILDS] - r0) / nsteps
        out["rebuild_each"] = out["rebuild"] / out["rebuilds_per_step"] if out["rebuilds_per_step"] else 0.0
        return out

    def rescale_box(self, sx, sy):
        """Stretch the box and the particle centres by (sx, sy) about the origin, keeping each
        particle's velocity relative to the Lees-Edwards shear flow (v_x - gamma_dot y), and
        rebuild the list (history carried): the compression of a periodic cell and the
        barostat's step. Raises ValueError where the box would fall below two cutoffs."""
        from dataclasses import replace

        b = self.box
        if not (sx > 0.0 and sy > 0.0 and math.isfinite(sx) and math.isfinite(sy)):
            raise ValueError(f"rescale factors ({sx!r}, {sy!r}) must be finite and > 0")
        rc = 2.0 * float(self.P[E.IR].max()) + self.skin
        if b.L * sx < 2.0 * rc or (b.periodic_y and b.Ly * sy < 2.0 * rc):
            raise ValueError(f"box {b.L * sx!r} x {b.Ly * sy!r} below twice the neighbour cutoff {2 * rc!r}")
        P = self.P
        y_old = P[E.IY].copy()
        P[E.IX] *= sx
        P[E.IY] *= sy
        P[E.IVX] += b.shear_rate * (P[E.IY] - y_old)
        off = self._geom[[E.G_LE_OFF, E.G_LE_OFF0]] * sx
        self.box = replace(b, L=b.L * sx, Ly=b.Ly * sy)
        self._geom = self._make_geom()
        self._geom[[E.G_LE_OFF, E.G_LE_OFF0]] = off
        self._rebuild()
        # the forces of the stretched state (as at set-up), so the next half kick uses them
        E.compute_forces(self.P, self.nb_start, self.nb_j, self.H, self._geom, self._law, False,
                         np.zeros(E.NACC))

    # ----------------------------------------------------------------- observables
    def field(self, name):
        """A per-particle field in original particle order (index = particle id)."""
        out = np.empty(self.n)
        out[self.pid] = self.P[E.FIELDS.index(name)]
        return out

    @property
    def le_offset(self):
        """Current x offset of the Lees-Edwards image one box up [m], in [0, L)."""
        return float(self._geom[E.G_LE_OFF])

    def kinetic_energy(self):
        """Translational and rotational kinetic energy [J] (2-tuple)."""
        P = self.P
        et = 0.5 * float(np.sum(P[E.IM] * (P[E.IVX] ** 2 + P[E.IVY] ** 2)))
        er = 0.5 * float(np.sum(P[E.II] * P[E.IOM] ** 2))
        return et, er

    def potential_energy(self):
        """Elastic energy in the contact springs [J]."""
        return float(E.potential_energy(self.P, self.nb_start, self.nb_j, self.H, self._geom,
                                        self._law))

    def momentum(self):
        """Total linear momentum (p_x, p_y) [kg m/s]."""
        P = self.P
        return float(np.sum(P[E.IM] * P[E.IVX])), float(np.sum(P[E.IM] * P[E.IVY]))

    def pairs(self):
        """The neighbour list as a set of (id_a, id_b) with id_a < id_b (original ids)."""
        out = set()
        for i in range(self.n):
            for k in range(self.nb_start[i], self.nb_start[i + 1]):
                a, b = int(self.pid[i]), int(self.pid[self.nb_j[k]])
                out.add((min(a, b), max(a, b)))
        return out

    # ----------------------------------------------------------------- checkpoint
    def state_dict(self):
        """Everything that determines the future of the run, as plain arrays and scalars.

        Saving and restoring this dict continues the run bit for bit (history, list, order and
        the forces of the last step included).
        """
        return {
            "P": self.P.copy(), "pid": self.pid.copy(), "nb_start": self.nb_start.copy(),
            "nb_j": self.nb_j.copy(), "H": self.H.copy(), "acc": self.acc.copy(),
            "step_count": np.int64(self.step_count), "dt": np.float64(self.dt),
            "skin": np.float64(self.skin), "inertia": np.str_(self.inertia),
            "threads": np.int64(self.threads),
            "box": np.array([float(v) for v in asdict(self.box).values()]),
            "law": self.law.as_array(),
            "le_offset": self._geom[[E.G_LE_OFF, E.G_LE_OFF0]].copy(),
        }

    @classmethod
    def from_state_dict(cls, d):
        """Rebuild a system from ``state_dict()`` output (no force re-evaluation)."""
        self = cls.__new__(cls)
        names = list(Box.__dataclass_fields__)
        bvals = dict(zip(names, np.asarray(d["box"]).tolist()))
        for k in ("walls", "periodic_y", "lees_edwards", "bin", "periodic_x"):
            if k in bvals:
                bvals[k] = bool(bvals[k])
        self.box = Box(**bvals)
        self.law = HookeHistory(*np.asarray(d["law"]).tolist())
        self.dt = float(d["dt"])
        self.skin = float(d["skin"])
        self.inertia = str(d["inertia"])
        self.threads = int(d["threads"]) if "threads" in d else 1
        P = np.ascontiguousarray(d["P"], dtype=np.float64)
        if P.shape[0] < E.NF:
            # a state saved before rows were appended to the layout (the bin's wall histories):
            # those rows are zero, as in any system that never touched such walls
            P = np.vstack([P, np.zeros((E.NF - P.shape[0], P.shape[1]))])
        self.P = np.ascontiguousarray(P).copy()
        self.pid = np.asarray(d["pid"], dtype=np.int64).copy()
        self.nb_start = np.asarray(d["nb_start"], dtype=np.int64).copy()
        self.nb_j = np.asarray(d["nb_j"], dtype=np.int64).copy()
        self.H = np.ascontiguousarray(d["H"], dtype=np.float64).copy()
        acc = np.asarray(d["acc"], dtype=np.float64)
        # a state saved before accumulator entries were appended (virial, bin walls): zeros
        self.acc = np.concatenate([acc, np.zeros(max(0, E.NACC - acc.size))])
        self.step_count = int(d["step_count"])
        self.time = self.step_count * self.dt
        self._geom = self._make_geom()
        if "le_offset" in d:
            self._geom[[E.G_LE_OFF, E.G_LE_OFF0]] = np.asarray(d["le_offset"], dtype=np.float64)
        self._law = self.law.as_array()
        return self
