"""Figures a job builds but a test does not render: the job's own figure code runs (its panels, its
curves), and the PNG's file holds what the test counts instead of pixels. Rendering a grid of 18
panels costs ~1 CPU-s; the pixels of one of each kind are checked by the tests that draw it."""
from pathlib import Path


def count_instead_of_drawing(monkeypatch, module, counted, describe) -> None:
    """Replace ``module._save`` (harness.output.plots' signature): a figure whose ``counted(path)`` is
    true is written as the text ``describe(fig)`` and closed as ``_save`` closes it; any other is drawn.
    Set before a job forks its drawing workers, so that they inherit it."""
    import matplotlib.pyplot as plt

    real_save = module._save

    def save(fig, path, *args, **kwargs):
        path = Path(path)
        if not counted(path):
            return real_save(fig, path, *args, **kwargs)
        path.write_text(describe(fig))
        if not kwargs.get("keep"):
            plt.close(fig)
        return path

    monkeypatch.setattr(module, "_save", save)


def panels_with_curves(fig) -> str:
    return f"{sum(1 for ax in fig.axes if ax.get_visible() and ax.lines)} panels"
