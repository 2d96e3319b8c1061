"""The export command's choices, in a module that imports nothing: the command line's parser is built from them
before any heavy module (Spot, networkx) is loaded, so that ``--time-limit`` and a Ctrl-C cover those imports."""

AUTOMATA = ("phi", "mission", "decoy", "product", "decoy-product")
FORMATS = ("yaml", "json", "graphml", "node-link", "hoa")
