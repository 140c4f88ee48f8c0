"""Plots an NVH engineer expects from the excitation preprocessor (PNG, matplotlib Agg).

Each function takes plain arrays in SI units and a file path, converts to the display
units written on its axes (deg, um, mm, 1e8 N/m) and returns the path.
"""
from __future__ import annotations

import io
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.layout_engine import PlaceHolderLayoutEngine  # noqa: E402
import numpy as np  # noqa: E402


PNG_LEVEL = 3  # zlib level of the harness' PNGs (benchmarks/README.md, "Round 6: figures")


def _save(fig, path, tight: bool = True, dpi: int = 130, keep: bool = False) -> Path:
    """Write ``fig`` as PNG and close it (``keep``: not, the caller draws it again); ``tight=False`` keeps
    a layout the caller set (cheaper for figures with many panels).

    The figure is drawn as ``savefig`` draws it (the same pixels) and written as an RGB PNG at zlib level
    :data:`PNG_LEVEL` when it is opaque, as every harness figure is: matplotlib writes RGBA at level 6,
    whose encoding was a fifth of an order-cut PNG's CPU time; RGB at level 3 takes half of it, and the
    files are 6 % smaller (the alpha channel, 255 everywhere, deflated too)."""
    from PIL import Image, PngImagePlugin

    path = Path(path)
    if tight:
        fig.tight_layout()
    if isinstance(fig.get_layout_engine(), PlaceHolderLayoutEngine):
        # what tight_layout() leaves: an engine that does nothing, but savefig draws a figure that has an
        # engine twice (the first time without output, for the layout): a third of such a figure's time
        fig.set_layout_engine(None)
    raw = io.BytesIO()
    dpi0 = fig.dpi
    fig.dpi = dpi  # as savefig(dpi=dpi) draws: the canvas' size below is the drawn one
    try:
        fig.savefig(raw, format="rgba", dpi=dpi)
        size = fig.canvas.get_width_height(physical=True)
    finally:
        fig.dpi = dpi0
    image = Image.frombuffer("RGBA", size, raw.getbuffer(), "raw", "RGBA", 0, 1)
    if image.getextrema()[3] == (255, 255):
        image = image.convert("RGB")
    info = PngImagePlugin.PngInfo()  # savefig's own metadata
    info.add_text("Software", f"Matplotlib version{matplotlib.__version__}, https://matplotlib.org/")
    image.save(path, format="png", compress_level=PNG_LEVEL, pnginfo=info, dpi=(dpi, dpi))
    if not keep:
        plt.close(fig)
    return path


def _title(ax, text: str, **kwargs):
    """``ax.set_title(text)`` at the place matplotlib's search would give it, without the search.

    At each draw (and each tight layout) matplotlib moves an axes' title clear of an x axis at the top
    and of the y axis' offset text, measuring the y tick labels for it: a tenth of a small figure's time.
    With the x axis at the bottom and no offset text (the data's final limits: call it last), the place
    is ``y=1.0`` and is given, so the figure is the same (the PNGs' bytes, benchmarks/README.md round 6)."""
    fmt = ax.yaxis.get_major_formatter()
    fmt.set_locs(ax.yaxis.get_majorticklocs())
    clear = (ax.xaxis.get_ticks_position() == "bottom" and ax.xaxis.get_label_position() == "bottom"
             and not fmt.get_offset())
    return ax.set_title(text, **({"y": 1.0} if clear else {}), **kwargs)


def plot_mesh_stiffness(path, phi, km_friction, km_dry, mesh_angle, label_op: str, n_cycles: int = 3):
    """km over a few mesh cycles vs pinion roll angle, with and without friction."""
    sel = phi < n_cycles * mesh_angle
    fig, ax = plt.subplots(figsize=(8, 4))
    deg = np.degrees(phi[sel])
    ax.plot(deg, km_dry[sel] / 1e8, label="without friction")
    ax.plot(deg, km_friction[sel] / 1e8, label=f"with friction ({label_op})")
    for c in range(n_cycles + 1):
        ax.axvline(np.degrees(c * mesh_angle), color="0.85", lw=0.8, zorder=0)
    ax.set_xlabel("pinion roll angle (deg); grey lines: one mesh cycle = one base pitch")
    ax.set_ylabel("mesh stiffness km (1e8 N/m)")
    ax.legend()
    ax.grid(alpha=0.3)
    _title(ax, "Time-varying mesh stiffness (eq. 20)")
    return _save(fig, path)


def plot_ste(path, phi, ste_wavy, ste_ideal, label_op: str):
    """Loaded STE over the excitation period: ideal teeth vs with surface errors."""
    fig, ax = plt.subplots(figsize=(9, 4))
    deg = np.degrees(phi)
    ax.plot(deg, ste_wavy * 1e6, lw=0.8, label="with surface errors")
    ax.plot(deg, ste_ideal * 1e6, lw=1.2, label="ideal surfaces")
    ax.set_xlabel("pinion roll angle (deg)")
    ax.set_ylabel("loaded STE along the line of action (um)")
    ax.legend()
    ax.grid(alpha=0.3)
    _title(ax, f"Loaded static transmission error (eqs. 22-25), {label_op}")
    return _save(fig, path)


def plot_contact_conditions(path, s, mu, sr, film_parameter, label_op: str):
    """Friction coefficient, slide-to-roll ratio and film parameter along the path of contact."""
    fig, axes = plt.subplots(3, 1, figsize=(7, 7), sharex=True)
    x = s * 1e3
    for ax, y, lab in zip(axes, (mu, sr, film_parameter),
                          ("friction coefficient mu (-)", "slide-to-roll ratio SR (-)",
                           "film parameter lambda (-)")):
        ax.plot(x, y)
        ax.axvline(0.0, color="k", lw=0.8, ls="--")
        ax.set_ylabel(lab)
        ax.grid(alpha=0.3)
    _title(axes[0], f"Contact conditions along the path, {label_op} (dashed: pitch point)")
    axes[-1].set_xlabel("position on the line of action from the pitch point towards the pinion tip (mm)")
    return _save(fig, path)


def plot_waviness_map(path, rho, z, eps, contact_lines, title: str):
    """Waviness of one developed flank (colour, um) with instantaneous contact lines drawn on it.

    ``contact_lines`` is a list of (rho_line, z_line) arrays in m. Drawn at equal scale in
    both directions, so the crest and contact-line angles on the plot are the true ones.
    """
    ratio = float(np.ptp(rho) / np.ptp(z)) if np.ptp(z) > 0 else 1.0
    fig, ax = plt.subplots(figsize=(8.0, min(10.0, 1.6 + 5.6 * ratio)))
    pcm = ax.pcolormesh(z * 1e3, rho * 1e3, eps * 1e6, shading="auto", cmap="RdBu_r")
    fig.colorbar(pcm, ax=ax, label="waviness (um)", shrink=min(1.0, 0.3 + ratio))
    for rl, zl in contact_lines:
        ax.plot(zl * 1e3, rl * 1e3, color="k", lw=1.0)
    ax.set_ylim(rho.min() * 1e3, rho.max() * 1e3)
    ax.set_xlim(z.min() * 1e3, z.max() * 1e3)
    ax.set_aspect("equal")
    ax.set_xlabel("axial position across the face width (mm)")
    ax.set_ylabel("roll distance on the flank (mm)")
    _title(ax, title)
    return _save(fig, path)


def plot_channels(path, phi, centroid_face, centroid_path, friction_force, mesh_angle, label_op: str,
                  n_cycles: int = 3):
    """Load centroid across the face and along the path, and the net friction force, over a few mesh cycles."""
    sel = phi < n_cycles * mesh_angle
    deg = np.degrees(phi[sel])
    fig, axes = plt.subplots(3, 1, figsize=(8.5, 7.5), sharex=True)
    for ax, y, lab in zip(axes, (centroid_face * 1e3, centroid_path * 1e3, friction_force),
                          ("load centroid\nacross the face,\nfrom mid face (mm)",
                           "load centroid\nalong the path,\nfrom the pitch point (mm)",
                           "net friction force\non the pinion\nalong e_r (N)")):
        ax.plot(deg, y[sel])
        for c in range(n_cycles + 1):
            ax.axvline(np.degrees(c * mesh_angle), color="0.85", lw=0.8, zorder=0)
        ax.set_ylabel(lab)
        ax.grid(alpha=0.3)
    _title(axes[0], f"Excitation channels beyond the TE, {label_op} (docs/excitation.md)")
    axes[-1].set_xlabel("pinion roll angle (deg); grey lines: one mesh cycle")
    return _save(fig, path)
