"""depal: the depalletizing plugin of htnexec (the paper's box selection and case studies).

Pure modules, importing no simulator: ``models`` (boxes, pallets, requests),
``geometry`` and ``graph`` (the dependency graph G), ``scores`` (h, l, s),
``grasping`` and ``selection`` (Algorithm 1), ``generator`` (random pallets),
``stability`` (pillars), ``experiments`` (case studies 1 and 2), ``plots`` and ``cli``.
Import what you need from those modules; this package imports nothing heavy.
"""

__version__ = "0.1.0"
