"""Figures of the closures against the solids fraction (``granflow closures plot``)."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from granflow.closures import get  # noqa: E402
from granflow.closures.state import ClosureState  # noqa: E402
from granflow.io.atomic import atomic_path  # noqa: E402


def _save(fig, path: Path) -> Path:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=120)
    plt.close(fig)
    return path


def frictional_figure(path: Path, state: ClosureState = ClosureState()) -> Path:
    """P_c, P_f and mu_f of both models against eps at the state's strain rate and theta."""
    eps = np.linspace(0.3, state.eps_max + 0.02, 800)
    fig, axes = plt.subplots(1, 3, figsize=(13, 4))
    for model, style in (("schaeffer", "-"), ("srivastava_sundaresan", "--")):
        params = ClosureState(**{**state.model_dump(), "model": model}).frictional_params()
        for div_v, colour in ((0.0, "C0"), (-0.5, "C1"), (0.5, "C2")):
            fr = get("frictional", model)(eps, state.theta, div_v, state.strain_sq, params)
            label = f"{'S-R-O' if model == 'schaeffer' else 'S-S'}, div v = {div_v:g} 1/s"
            for ax, q in zip(axes, (fr.p_c, fr.p_f, fr.mu_f)):
                ax.semilogy(eps, np.where(q > 0, q, np.nan), style, color=colour, label=label)
    for ax, name in zip(axes, ("P_c [Pa]", "P_f [Pa]", "mu_f [Pa s]")):
        ax.set_xlabel("eps_s")
        ax.set_ylabel(name)
        ax.axvline(state.eps_max, color="k", lw=0.5)
        ax.axvline(state.eps_min, color="k", lw=0.5, ls=":")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.suptitle(f"Frictional closures (delta = {state.delta} deg, eps_min = {state.eps_min}, "
                 f"eps_max = {state.eps_max}, S:S = {state.strain_sq:g} 1/s^2, theta = {state.theta:g} m^2/s^2)")
    fig.tight_layout()
    return _save(fig, path)


def kinetic_figure(path: Path, state: ClosureState = ClosureState()) -> Path:
    """g0 and the Lun et al. quantities against eps at the state's theta."""
    eps = np.linspace(1e-3, 0.85, 500)
    kin = get("kinetic", "lun")(eps, state.theta, state.kinetic_params())
    fig, axes = plt.subplots(2, 3, figsize=(13, 7))
    for ax, (name, q) in zip(axes.flat, (("g0 [-]", kin.g0), ("P_s [Pa]", kin.p_s), ("mu_s [Pa s]", kin.mu_s),
                                        ("mu_b [Pa s]", kin.mu_b), ("kappa_s [kg/(m s)]", kin.kappa_s),
                                        ("rho_s J_s [W/m^3]", kin.dissipation))):
        ax.semilogy(eps, q)
        ax.set_xlabel("eps_s")
        ax.set_ylabel(name)
        ax.grid(alpha=0.3)
    fig.suptitle(f"Lun et al. kinetic theory, Carnahan-Starling g0 (d = {state.d} m, rho_s = {state.rho_s}, "
                 f"e = {state.e}, theta = {state.theta:g} m^2/s^2)")
    fig.tight_layout()
    return _save(fig, path)


def write_closure_figures(out_dir: str | Path, state: ClosureState = ClosureState()) -> list[Path]:
    """Write ``frictional.png`` and ``kinetic.png`` into ``out_dir``; return their paths."""
    out_dir = Path(out_dir)
    return [frictional_figure(out_dir / "closures_frictional.png", state),
            kinetic_figure(out_dir / "closures_kinetic.png", state)]


__all__ = ["write_closure_figures", "frictional_figure", "kinetic_figure"]
