"""Model files: the versioned, checksummed manifest + arrays format, the model kinds and the
reverse-pair table.

Import the modules themselves (``from revtool.files.modelfile import ...``); this package
imports nothing, so loading one module costs only that module.
"""
