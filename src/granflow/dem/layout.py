"""The DEM engine's data layout: rows of the particle array, entries of the law, geometry and
accumulator arrays (docs/numerics.md#dem).

Particles are one C-contiguous float64 array ``P`` of shape (NF, N) whose rows are the
per-particle fields (``P[IX]`` is x, ``P[IVX]`` is v_x, ...), so each field is contiguous and a
spatial re-sort is one column permutation. The kernels take the law and geometry as small
float64 arrays rather than closing over them, so one cached compilation serves every case.
"""

# particle fields (rows of P)
IX, IY, IVX, IVY, IOM, IFX, IFY, ITQ, IR, IM, II, IWLO, IWHI, IX0, IY0 = range(15)
NF = 15
FIELDS = ("x", "y", "vx", "vy", "omega", "fx", "fy", "torque", "radius", "mass", "inertia",
          "wall_hist_lo", "wall_hist_hi", "x_ref", "y_ref")

# law array entries: particle-particle, then particle-wall
LAW_FIELDS = ("k_n", "k_t", "gamma_n", "gamma_t", "mu", "k_n_w", "k_t_w", "gamma_n_w",
              "gamma_t_w", "mu_w")

# geometry array entries
G_L, G_LY, G_PERY, G_WALLS, G_SKIN, G_CELL, G_ULO, G_UHI, G_GX, G_GY, G_DT = range(11)
GEOM_FIELDS = ("L", "Ly", "periodic_y", "walls", "skin", "cell", "U_lo", "U_hi", "g_x", "g_y",
               "dt")

# accumulator entries (sums over steps, reset by the caller)
A_STEPS, A_FX_LO, A_FY_LO, A_FX_HI, A_FY_HI, A_REBUILDS, A_MAXOVL = range(7)
NACC = 7
