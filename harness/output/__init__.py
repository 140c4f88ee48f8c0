"""What the jobs write and show, shared by all of them: :mod:`.nvh_files` (UFF 58 with pyuff,
ASAM MDF4 with asammdf), :mod:`.plots` (the excitation figures and the common plot
helpers), :mod:`.report` (self-contained HTML) and :mod:`.progress` (terminal progress).
"""
import lazy_loader

# public name -> its module, imported on first use: importing a package costs nothing,
# and no __init__ imports its own modules (the import contracts see the real edges)
__getattr__, __dir__, __all__ = lazy_loader.attach(__name__, submod_attrs={
    "nvh_files": ["write_order_cuts_uff", "write_spectra_uff", "read_uff", "write_mdf", "read_mdf",
                  "write_csv"],
    "report": ["write_report"],
    "progress": ["Progress"],
})
