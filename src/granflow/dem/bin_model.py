"""The DEM bin discharge as a steppable model (case ``bin_dem``; its run is
``granflow.runs.bin_dem``; docs/physics.md#dem-bin).

Phases: (0) settle: the lattice collapses onto the shut plate; every ``settle_check`` seconds
(from ``settle_min`` on) the kinetic energy is compared with the potential-energy scale
E_p = sum_i m_i g (y_i - y_p); once KE < ``settle_ke`` E_p (or at ``settle_max``, said in the
output) the orifice opens. (1) discharge for ``t_discharge`` seconds: every ``record_interval``
the model counts the disks that crossed the plate's plane since the last record (down minus
up, by area: the mass through the orifice is rho_s times that), recycles or removes the disks
below the recycle line and makes a time-series row. Every event falls on a fixed step number
(the record and check intervals are whole numbers of steps, counted from the opening), so a
run resumed from a checkpoint takes exactly the steps of an uninterrupted one.

Recycling (``recycle`` True): a disk below the line is put back at a random free spot (it
overlaps nothing) in the insertion band, from ``insert_gap`` above the top of the settled bed
(measured at the opening: its 99.5th percentile height plus a diameter) up to ``insert_band``
higher, with velocity ``v_insert`` downwards and no spin or history; it falls onto the bed.
The band, not a line, because a line of disks nearly at rest is cleared only as fast as they
fall their own diameter (~14 ms for 1 mm): an 8 cm line takes about 6 disks per ms, less than
the 14-20 mm orifices discharge (7-10 per ms), and the first runs lost their fill height that
way (20 to 16 cm at 16 mm, with thousands of disks falling below the bin). A disk that finds no
room stays below and is tried again at the next record; their number is recorded
(``n_waiting``), with the bed's height at the opening and at the end, and the run warns when
they pile up. The count and the fill height are held.
Without recycling the disk is removed (the plain emptying discharge); the counts say how many.
"""
from __future__ import annotations

import math

import numpy as np

from granflow.dem import engine as E
from granflow.dem.bin_cases import BinDEMParams, bin_system
from granflow.dem.bin_measure import overlap_stats, slab_flux, window_fraction
from granflow.dem.stepping import SystemStepper
from granflow.dem.system import DEMSystem

__all__ = ["BinDEMModel", "SERIES"]

SERIES = ("time", "phase", "n_bin", "n_total", "area_down", "area_up", "W_slab", "eps_bulk", "kinetic_energy",
          "potential_scale", "bed_height", "plate_force_y", "side_force_y", "n_recycled", "n_removed",
          "max_overlap", "overlap_max_now", "overlap_p999_now", "overlap_x", "overlap_y", "n_waiting")


class BinDEMModel(SystemStepper):
    """Fill, settle, open, discharge (module docstring). Times in seconds."""

    def __init__(self, params: BinDEMParams, t_discharge=2.0, recycle=True, settle_ke=1e-6, settle_min=0.2,
                 settle_max=1.0, settle_check=0.01, record_interval=1e-3, field_from=0.3, field_interval=5e-3,
                 field_dx=0.002, field_dy=0.0025, slab_over_d=2.0, bulk_window=(0.03, 0.06, 0.04),
                 v_insert=0.01, insert_gap=0.005, insert_band=0.02, threads=1, system: DEMSystem | None = None):
        self.params = p = params
        dt = p.dt
        self.t_discharge = float(t_discharge)
        self.recycle = bool(recycle)
        self.settle_ke = float(settle_ke)
        self.check_steps = max(1, int(round(settle_check / dt)))
        self.settle_min_steps = int(math.ceil(settle_min / dt))
        self.settle_max_steps = max(self.settle_min_steps, int(math.ceil(settle_max / dt)))
        self.record_steps = max(1, int(round(record_interval / dt)))
        self.discharge_steps = int(math.ceil(t_discharge / dt / self.record_steps)) * self.record_steps
        self.field_from_steps = int(math.ceil(field_from / dt))
        self.field_steps = max(self.record_steps, int(round(field_interval / dt / self.record_steps)) * self.record_steps)
        self.field_grid = (field_dx, field_dy)
        self.slab_h = slab_over_d * p.d
        self.bulk_window = tuple(float(v) for v in bulk_window)
        self.v_insert = float(v_insert)
        self.insert_gap = float(insert_gap)
        self.insert_band = float(insert_band)
        self.y_insert = math.nan     # set at the opening (the band's bottom)
        self.n_waiting = 0           # disks below the recycle line that found no room yet
        self.system = system if system is not None else bin_system(p, threads=threads)
        self.n0 = self.system.n
        self.phase = 0
        self.open_step = -1          # step count at the opening
        self.settled = False
        self.above = np.ones(self.n0, dtype=np.bool_)   # by particle id: centre above the plate
        self.area_down = 0.0
        self.area_up = 0.0
        self.n_recycled = 0
        self.n_removed = 0
        self.pending_series = None
        self.sample_due = False
        self._init_stepper()

    # ---- protocol
    @property
    def t_open(self):
        return self.open_step * self.params.dt if self.open_step >= 0 else math.nan

    @property
    def finished(self):
        return self.phase == 1 and self.system.step_count >= self.open_step + self.discharge_steps

    @property
    def stop_time_bound(self):
        """The latest the run can end [s] (settling to settle_max)."""
        return (self.settle_max_steps + self.discharge_steps) * self.params.dt

    def step(self):
        self.pending_series = None
        self.sample_due = False
        s = self.system.step_count
        if self.phase == 0:
            target = min((s // self.check_steps + 1) * self.check_steps, self.settle_max_steps)
            if not self._advance(target - s):
                return
            s = self.system.step_count
            if s >= self.settle_min_steps:
                ke = sum(self.system.kinetic_energy())
                self.settled = ke < self.settle_ke * self.potential_scale()
                if self.settled or s >= self.settle_max_steps:
                    self._open()
            self._record()
            return
        k = s - self.open_step
        if not self._advance((k // self.record_steps + 1) * self.record_steps - k):
            return
        self._count_crossings()
        self._leave()
        k = self.system.step_count - self.open_step
        self.sample_due = k >= self.field_from_steps and k % self.field_steps == 0
        self._record()

    def _open(self):
        sys_ = self.system
        sys_.set_box(self.params.box(open_orifice=True))
        self.phase = 1
        self.open_step = sys_.step_count
        self.above[:] = False
        self.above[sys_.pid] = sys_.P[E.IY] >= self.params.plate_y
        y = sys_.P[E.IY][sys_.P[E.IY] >= self.params.plate_y]
        top = float(np.percentile(y, 99.5)) if y.size else self.params.plate_y
        self.y_insert = min(top + self.params.d + self.insert_gap, sys_.box.Ly - self.params.d)

    # ---- the discharge's bookkeeping
    def potential_scale(self):
        """E_p = sum m_i g (y_i - y_p) over the disks above the plate [J]."""
        P = self.system.P
        h = P[E.IY] - self.params.plate_y
        return float(np.sum(P[E.IM] * self.params.g * np.maximum(h, 0.0)))

    def _count_crossings(self):
        P = self.system.P
        pid = self.system.pid
        now = P[E.IY] >= self.params.plate_y
        before = self.above[pid]
        area = math.pi * P[E.IR] ** 2
        self.area_down += float(np.sum(area[before & ~now]))
        self.area_up += float(np.sum(area[~before & now]))
        self.above[pid] = now

    def _leave(self):
        """Recycle or remove the disks below the recycle line."""
        sys_ = self.system
        low = np.flatnonzero(sys_.P[E.IY] < self.params.recycle_y)
        if low.size == 0:
            return
        if not self.recycle:
            keep = np.ones(sys_.n, dtype=np.bool_)
            keep[low] = False
            if keep.any():
                sys_.remove(keep)
                self.n_removed += int(low.size)
            return
        # a generator per event, from the seed and the step: the same on a resumed run
        rng = np.random.default_rng([self.params.seed, sys_.step_count])
        x = sys_.P[E.IX].copy()
        y = sys_.P[E.IY].copy()
        r = sys_.P[E.IR]
        y0 = self.y_insert
        y1 = max(y0, min(y0 + self.insert_band, sys_.box.Ly - self.params.d))
        reach = 2.5 * self.params.d * (1.0 + self.params.spread)
        near = (y > y0 - reach) & (y < y1 + reach)
        xs, ys, rs = x[near], y[near], r[near]
        put, px, py = [], [], []
        W = self.params.width
        for i in low:
            ri = r[i]
            for _ in range(20):   # a free spot in the band (the rain there is dilute)
                xi = rng.uniform(ri, W - ri)
                yi = rng.uniform(y0, y1) if y1 > y0 else y0
                if not np.any((xs - xi) ** 2 + (ys - yi) ** 2 < (rs + ri) ** 2):
                    break
            else:
                continue   # no room now: it stays below and is put back at the next record
            xs, ys, rs = np.append(xs, xi), np.append(ys, yi), np.append(rs, ri)
            put.append(i)
            px.append(xi)
            py.append(yi)
        self.n_waiting = int(low.size - len(put))
        if put:
            idx = np.array(put, dtype=np.int64)
            pids = sys_.pid[idx].copy()
            sys_.relocate(idx, np.array(px), np.array(py), 0.0, -self.v_insert)
            self.above[pids] = True
            self.n_recycled += len(put)

    def _record(self):
        sys_ = self.system
        p = self.params
        P = sys_.P
        acc = sys_.acc
        n = max(acc[E.A_STEPS], 1.0)
        y = P[E.IY]
        inbin = y >= p.plate_y
        c = 0.5 * p.width
        ylo, yhi, bw = self.bulk_window
        et, er = sys_.kinetic_energy()
        omax, o999, ox, oy = overlap_stats(sys_, p.plate_y)
        # bed height: twice the median height of the disks in the bin (a uniform bed's top; the
        # few recycled disks in flight above it barely move the median)
        hb = 2.0 * float(np.median(y[inbin]) - p.plate_y) if inbin.any() else 0.0
        rec = [sys_.time, float(self.phase), float(inbin.sum()), float(sys_.n), self.area_down, self.area_up,
               slab_flux(y, P[E.IVY], P[E.IR], p.rho_s, p.plate_y, self.slab_h),
               window_fraction(P[E.IX], y, P[E.IR], c - 0.5 * bw, c + 0.5 * bw, p.plate_y + ylo, p.plate_y + yhi),
               et + er, self.potential_scale(), hb, acc[E.A_BIN_FY_PLATE] / n, acc[E.A_BIN_FY_SIDES] / n,
               float(self.n_recycled), float(self.n_removed), acc[E.A_MAXOVL], omax, o999, ox, oy,
               float(self.n_waiting)]
        self.pending_series = np.array(rec, dtype=np.float64)
        acc[:] = 0.0

    def diagnostics(self):
        return {"particle_steps_per_s": self.particle_steps_per_s,
                "phase": "settle" if self.phase == 0 else "discharge"}

    def progress_text(self):
        d = self.diagnostics()
        return f"{d['phase']}, {d['particle_steps_per_s'] / 1e6:.1f} M particle-steps/s"

    def state(self):
        st = {f"sys_{k}": v for k, v in self.system.state_dict().items()}
        st.update(model_phase=np.int64(self.phase), model_open_step=np.int64(self.open_step),
                  model_settled=np.int64(self.settled), model_above=self.above.copy(),
                  model_area=np.array([self.area_down, self.area_up]), model_y_insert=np.float64(self.y_insert),
                  model_counts=np.array([self.n_recycled, self.n_removed, self.n_waiting], dtype=np.int64))
        return st

    def load_state(self, st):
        self.system = DEMSystem.from_state_dict({k[4:]: v for k, v in st.items() if k.startswith("sys_")})
        self.phase = int(st["model_phase"])
        self.open_step = int(st["model_open_step"])
        self.settled = bool(st["model_settled"])
        self.above = np.asarray(st["model_above"], dtype=np.bool_).copy()
        self.area_down, self.area_up = (float(v) for v in st["model_area"])
        self.y_insert = float(st["model_y_insert"])
        counts = [int(v) for v in st["model_counts"]]
        self.n_recycled, self.n_removed = counts[:2]
        self.n_waiting = counts[2] if len(counts) > 2 else 0
        self.pending_series = None
        self.sample_due = False
        self._problem = None
