"""The model file (``models/*.toml``): schema, validation, SI conversion, the model hash.

Every other layer reads a :class:`Model`; nothing here imports the rest of the package.

* :func:`load_model`, :func:`parse_model`, :func:`with_overrides`: read, validate and convert
  to SI (a wrong key raises :class:`ModelError` naming the file and the key path), in
  :mod:`.schema`; below it :mod:`.keys` (which keys exist), :mod:`.conversion` (key by key),
  :mod:`.consistency` (cross-key checks), :mod:`.data_files` (the files a model reads);
* :data:`MM`, :data:`UM`, :data:`DEG`, :data:`RPM`: the display units of the file's keys in SI (:mod:`.units`);
* :mod:`.csv_data`: the convention of the measured-data CSV files (comments, header, line numbers).
"""
from reducer_fmu import _lazy

# public name -> its module, imported on first use: importing a package costs nothing,
# and no __init__ imports its own modules (the import contracts see the real edges)
__getattr__, __dir__, __all__ = _lazy.attach(__name__, submod_attrs={
    "schema": ["DEFAULT_MODEL", "Model", "load_model", "parse_model", "with_overrides", "model_hash",
              "coast_surface"],
    "conversion": ["ModelError"],
    "data_files": ["referenced_files"],
    "units": ["MM", "UM", "DEG", "RPM"],
    "csv_data": ["data_rows"],
})
