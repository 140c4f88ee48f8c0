"""The harness' one PNG writer (harness.output.plots._save) and the cheaper ways its figures are drawn give the
figure matplotlib's own savefig and set_title give: the same decoded pixels (RGB for an opaque figure, RGBA
otherwise), the same bytes for a title placed without matplotlib's search; the run-up's excitation figures
draw the waviness map once for both speeds."""
import numpy as np
from PIL import Image

from harness.output import plots


def _figure(transparent: bool = False):
    fig, (ax, low) = plots.plt.subplots(2, 1, figsize=(4.0, 3.0))
    x = np.linspace(0.0, 10.0, 200)
    ax.plot(x, np.sin(x), lw=1.1, label="sin")
    ax.axvspan(2.0, 3.0, color="0.88", zorder=0)
    ax.text(5.0, 0.5, "5065 rpm\n1639 Hz", fontsize=6.5, ha="center")
    ax.legend(fontsize=7)
    low.pcolormesh(np.arange(6), np.arange(4), np.arange(24.0).reshape(4, 6), shading="nearest")
    if transparent:
        fig.patch.set_alpha(0.0)
    fig.subplots_adjust(left=0.15, right=0.95, bottom=0.1, top=0.9)
    return fig


def _pixels(path):
    return np.asarray(Image.open(path))


def test_the_png_has_the_pixels_savefig_draws(tmp_path):
    for transparent in (False, True):
        fig = _figure(transparent)
        fig.savefig(tmp_path / "savefig.png", dpi=110)
        plots._save(fig, tmp_path / "ours.png", tight=False, dpi=110)
        theirs, ours = Image.open(tmp_path / "savefig.png"), Image.open(tmp_path / "ours.png")
        assert theirs.mode == "RGBA"
        assert ours.mode == ("RGBA" if transparent else "RGB")
        assert ours.info["Software"] == theirs.info["Software"]
        assert ours.info["dpi"] == theirs.info["dpi"]
        a, b = _pixels(tmp_path / "savefig.png"), _pixels(tmp_path / "ours.png")
        if not transparent:
            assert (a[..., 3] == 255).all()
            a = a[..., :3]
        assert a.shape == b.shape and np.array_equal(a, b), f"transparent={transparent}"


def test_a_tight_figure_is_drawn_once_with_the_pixels_savefig_draws(tmp_path, monkeypatch):
    """tight_layout() leaves a do-nothing layout engine on the figure, for which savefig draws it twice: the
    writer draws it once, the same pixels."""
    fig = _figure()
    fig.tight_layout()
    fig.savefig(tmp_path / "savefig.png", dpi=130)
    draws = []
    real = type(fig).draw
    monkeypatch.setattr(type(fig), "draw", lambda self, renderer: draws.append(1) or real(self, renderer))
    fig = _figure()
    plots._save(fig, tmp_path / "ours.png", tight=True)
    assert len(draws) == 1
    assert np.array_equal(_pixels(tmp_path / "savefig.png")[..., :3], _pixels(tmp_path / "ours.png"))


def _title_png(path, title_with, offset: bool, top_ticks: bool = False) -> bytes:
    fig, ax = plots.plt.subplots(figsize=(5.0, 3.0))
    x = np.linspace(0.0, 1.0, 50)
    ax.plot(x, 1e-9 * (1.0 + x) if offset else 1.0 + x)  # 1e-9: an offset text at the y axis' top
    if top_ticks:
        ax.xaxis.tick_top()
    ax.set_xlabel("x")
    title = "a title as wide as the axes, over the y axis' offset text, " * 2
    if title_with == "helper":
        plots._title(ax, title, fontsize=9)
    else:
        ax.set_title(title, fontsize=9)
    return plots._save(fig, path).read_bytes()


def test_a_title_without_the_search_is_where_the_search_puts_it(tmp_path):
    """The helper gives set_title's PNG: at y=1.0 where matplotlib's search gives that, and left to the
    search where it moves the title (over the y axis' offset text, above x ticks at the top)."""
    for offset, top in ((False, False), (True, False), (False, True)):
        ours = _title_png(tmp_path / "ours.png", "helper", offset, top)
        theirs = _title_png(tmp_path / "theirs.png", "set_title", offset, top)
        assert ours == theirs, f"offset text {offset}, x ticks at the top {top}"


def test_the_excitation_figures_draw_the_waviness_map_once(tmp_path, monkeypatch):
    """Both speeds' folders have the same waviness_map.png, drawn once; the report lists it once."""
    from harness.runup import report
    from harness.runup.fmu_model import load_model
    from conftest import DEFAULT_MODEL

    drawn = []

    def stub(name):
        def draw(path, *args, **kwargs):
            drawn.append(name)
            path.write_bytes(f"{name} {len(drawn)}".encode())
            return path
        return draw

    for name in ("plot_mesh_stiffness", "plot_ste", "plot_contact_conditions", "plot_channels", "plot_waviness_map"):
        monkeypatch.setattr(plots, name, stub(name))
    figures = report.excitation_figures(tmp_path, load_model(DEFAULT_MODEL), 120.0, [1000.0, 6000.0])
    assert drawn.count("plot_waviness_map") == 1 and drawn.count("plot_ste") == 2
    maps = [tmp_path / "excitation" / f"{rpm}rpm" / "waviness_map.png" for rpm in (1000, 6000)]
    assert maps[0].read_bytes() == maps[1].read_bytes()
    assert [p.stem for p, _ in figures].count("waviness_map") == 1
    assert len(figures) == 9 and all(p.exists() for p, _ in figures)
